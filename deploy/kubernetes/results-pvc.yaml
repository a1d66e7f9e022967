# The output folder every shard writes into: it must be mountable by many pods at
# once (ReadWriteMany, e.g. NFS or CephFS) and support flock (the per-run locks).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: skyisles-results
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 2Gi
