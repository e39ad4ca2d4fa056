# The merge of the Indexed Job's shards (run when sweep-indexed-job.yaml has
# completed: `kubectl wait --for=condition=complete job/plant-sim-severity-thruster`).
apiVersion: batch/v1
kind: Job
metadata:
  name: plant-sim-severity-thruster-merge
spec:
  completions: 1
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: odin-ftc/plant-sim:latest
          command: ["/bin/sh", "-c"]
          args: ["exec plant-sim merge /study/shard-* --out /study/merged"]
          volumeMounts:
            - name: study
              mountPath: /study
      volumes:
        - name: study
          persistentVolumeClaim:
            claimName: plant-sim-study
