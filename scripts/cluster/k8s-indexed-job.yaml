# A sharded study as a Kubernetes Indexed Job: pod i (JOB_COMPLETION_INDEX, from 0) runs
# shard i+1 of 8 and writes its part to the shared volume; when the Job completes, run
# `collector-hil merge /data/parts -o /data/sweep` (docs/cluster.md). Checked offline with
# kubernetes-validate against its bundled Kubernetes 1.37 schemas, `--strict`
# (`pip install kubernetes-validate==1.37.0`; .ci/run runs it when installed).
apiVersion: batch/v1
kind: Job
metadata:
  name: collector-hil-sweep
  labels:
    app.kubernetes.io/name: collector-hil
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: collector-hil
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          # An image with the collector-hil binary on PATH (see docs/cluster.md).
          image: registry.example/collector-hil:0.1.0
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec collector-hil sweep -c tacrv-1972 --step "0.5 mph"
              --shard "$((JOB_COMPLETION_INDEX + 1))/8" --output /data/parts
          env:
            - name: RAYON_NUM_THREADS
              value: "2"
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: collector-hil-data
