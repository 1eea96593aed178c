# The merge of the shards that batch-job.yaml's pods wrote to the shared volume: /data/shard-0
# … /data/shard-3 become one batch, /data/batch, with the tables the whole batch writes.
# Apply it once `kubectl wait --for=condition=complete job/swarm-batch-shards` has returned.
#
# It exits 0 when every run of the batch succeeded and 1 when the tables are written but some
# run did not succeed: both are results, so neither is retried; 2 (the shards do not make one
# batch, a shard missing, …) is an error, with the reason in `kubectl logs job/swarm-batch-merge`.
apiVersion: batch/v1
kind: Job
metadata:
  name: swarm-batch-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: uav-swarm:local
          imagePullPolicy: Never
          args:
            - batch
            - merge
            - /data/shard-0
            - /data/shard-1
            - /data/shard-2
            - /data/shard-3
            - --out
            - /data/batch
            - --force
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: swarm-batch
