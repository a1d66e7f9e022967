# kubectl apply -k deploy/kubernetes: the results volume and the sharded experiment
# Job. Once the Job is done, deploy/kubernetes/merge-job.yaml writes the report.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - results-pvc.yaml
  - experiment-job.yaml
