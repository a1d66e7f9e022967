# `skyisles experiment` split over the pods of an Indexed Job: pod I
# (JOB_COMPLETION_INDEX) does the runs whose index (`--list`) is I modulo --tasks.
# --tasks must equal `completions`. The image is deploy/container/Dockerfile's.
apiVersion: batch/v1
kind: Job
metadata:
  name: skyisles-experiment
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  # A pod that failed is retried: it skips the runs already finished.
  backoffLimit: 16
  template:
    metadata:
      labels:
        app.kubernetes.io/name: skyisles
    spec:
      restartPolicy: Never
      securityContext:
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
      containers:
        - name: shard
          image: skyisles:latest
          args: ["experiment", "/opt/skyisles/experiments/all.toml", "--profile", "quick", "--out", "/results/quick", "--tasks", "8", "--jobs", "2"]
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            - name: results
              mountPath: /results
            # The hybrid and islands methods' shared memory.
            - name: shm
              mountPath: /dev/shm
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: skyisles-results
        - name: shm
          emptyDir:
            medium: Memory
            sizeLimit: 256Mi
