# The tables, figures and REPORT.md from whatever runs the experiment Job finished
# (naming the missing ones), once it has ended:
#
#   kubectl wait --for=condition=complete --timeout=24h job/skyisles-experiment
#   kubectl apply -f deploy/kubernetes/merge-job.yaml
#
# (A Job whose pods failed beyond backoffLimit ends with condition=failed instead;
# merge then too, and rerun the experiment Job for the missing runs.)
apiVersion: batch/v1
kind: Job
metadata:
  name: skyisles-experiment-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
      containers:
        - name: merge
          image: skyisles:latest
          args: ["experiment", "/opt/skyisles/experiments/all.toml", "--profile", "quick", "--out", "/results/quick", "--no-run"]
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: skyisles-results
