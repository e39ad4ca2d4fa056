# A plant-sim study as a Kubernetes Indexed Job: one shard per completion
# index (--shard auto reads JOB_COMPLETION_INDEX, set by Kubernetes, and
# JOB_COMPLETIONS, set below to spec.completions). The shards write to a
# shared volume; run the merge afterwards (k8s/merge-job.yaml, or
# `plant-sim merge /study/shard-* --out /study/merged` anywhere).
#
# Not run in this repository's CI (no cluster here): .ci/studies.sh checks
# this file against the batch/v1 Job schema (scripts/k8s/check_job.py).
apiVersion: batch/v1
kind: Job
metadata:
  name: plant-sim-severity-thruster
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: odin-ftc/plant-sim:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec plant-sim sweep --scenario case1
              --axis 'fault[0].severity=0:1:11' --axis 'fault[0].thruster=1:8:8'
              --method all --runs 1 --jobs 1
              --shard auto --out /study/shard-$JOB_COMPLETION_INDEX --json > /dev/null
          env:
            - name: JOB_COMPLETIONS
              value: "4"
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: study
              mountPath: /study
      volumes:
        - name: study
          persistentVolumeClaim:
            claimName: plant-sim-study
