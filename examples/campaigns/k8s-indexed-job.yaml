# A campaign as a Kubernetes Indexed Job: 8 shards, 4 pods at a time, each writing its folder
# to a shared volume; `t3d mission merge /results/shard-* --out /results/merged` then joins them.
# The image is one built from this repository with t3d on its PATH and the specs and plans at
# /work (see docs/campaigns.md).
apiVersion: batch/v1
kind: Job
metadata:
  name: t3-campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 4
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: t3d:latest
          workingDir: /work
          command: ["t3d", "mission", "campaign", "examples/campaigns/square-wind-imu.toml",
                    "--shard", "auto", "--out", "/results/shard-$(JOB_COMPLETION_INDEX)"]
          env:
            # Kubernetes gives each pod its index; the count it does not: it is `completions`.
            - name: JOB_COMPLETIONS
              value: "8"
            - name: JOB_COMPLETION_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: t3-campaign-results
