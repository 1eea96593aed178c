# A `launch batch` split over a Kubernetes Indexed Job: pod I runs shard I/N of the batch.
# Shards are counted from 0, like $JOB_COMPLETION_INDEX, so the index goes into --shard as it
# is; Kubernetes expands $(JOB_COMPLETION_INDEX) in `args` itself (the image has no shell).
# Every pod writes its shard to /data/shard-I on one shared volume; batch-merge.yaml then
# merges them into /data/batch.
#
#   kubectl create configmap swarm-scenarios --from-file=scenarios/paper.toml
#   kubectl apply -f docs/cluster/batch-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/swarm-batch-shards
#   kubectl apply -f docs/cluster/batch-merge.yaml
#
# The image is the one docker/build-offline.sh builds (uav-swarm:local, entrypoint `launch`);
# there is no registry here, so load it into every node first (`kind load docker-image`,
# `minikube image load`, or `docker save` | `ctr -n k8s.io images import -` on each node), or
# push it to your registry and change `image` below.
#
# To change the number of shards N, change `completions`, the `/4` of --shard (they must
# agree: a shard refuses an index outside 0..N-1), and the folders listed in batch-merge.yaml.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swarm-batch
spec:
  # Every shard pod and the merge mount it, possibly on different nodes.
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: swarm-batch-shards
spec:
  completionMode: Indexed
  completions: 4 # N: one pod per shard, indices 0..3
  parallelism: 4 # shards running at once
  # A shard exits 0 once its share has run (whatever the runs' statuses) and 2 on bad input,
  # which no retry mends; a retried pod replaces its own earlier shard (--force).
  backoffLimitPerIndex: 1
  podFailurePolicy:
    rules:
      - action: FailIndex
        onExitCodes:
          containerName: shard
          operator: In
          values: [2]
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: uav-swarm:local
          imagePullPolicy: Never
          args:
            - batch
            - --base
            - /scenarios/paper.toml
            - --uavs
            - 5,10,15,20
            - --seeds
            - 0..100
            - --engine
            - inproc
            - --jobs
            - "2"
            - --shard
            - $(JOB_COMPLETION_INDEX)/4
            - --out
            - /data/shard-$(JOB_COMPLETION_INDEX)
            - --force
            - --quiet
          resources:
            requests:
              cpu: "2" # --jobs
              memory: 1Gi
          volumeMounts:
            - name: data
              mountPath: /data
            - name: scenarios
              mountPath: /scenarios
              readOnly: true
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: swarm-batch
        - name: scenarios
          configMap:
            name: swarm-scenarios
