#!/usr/bin/env python3
"""Checks Kubernetes Job manifests against the batch/v1 Job schema.

The schema here is the part of the Kubernetes API's batch/v1 Job (v1.24+,
https://kubernetes.io/docs/reference/kubernetes-api/workload-resources/job-v1/)
that these manifests use, written out as JSON Schema with the API's types
and enums, unknown fields refused (as `kubectl apply --validate=strict`
does), plus the API server's own rules for Indexed Jobs: completionMode
Indexed needs completions, and restartPolicy must be Never or OnFailure.
No cluster runs here, so this is what CI can check: the manifests are
well-formed Jobs. Usage: check_job.py FILE.yaml…  (exit 1 on any error).
"""
import sys

import jsonschema
import yaml

QUANTITY = {"anyOf": [{"type": "string", "pattern": r"^[0-9.]+([eE][0-9]+)?(m|k|Ki|M|Mi|G|Gi|T|Ti)?$"}, {"type": "integer"}]}
STRICT = {"additionalProperties": False}
CONTAINER = {
    "type": "object",
    **STRICT,
    "required": ["name"],
    "properties": {
        "name": {"type": "string", "pattern": "^[a-z0-9]([-a-z0-9]*[a-z0-9])?$", "maxLength": 63},
        "image": {"type": "string"},
        "command": {"type": "array", "items": {"type": "string"}},
        "args": {"type": "array", "items": {"type": "string"}},
        "workingDir": {"type": "string"},
        "env": {
            "type": "array",
            "items": {"type": "object", **STRICT, "required": ["name"], "properties": {"name": {"type": "string"}, "value": {"type": "string"}, "valueFrom": {"type": "object"}}},
        },
        "resources": {
            "type": "object",
            **STRICT,
            "properties": {k: {"type": "object", "additionalProperties": QUANTITY} for k in ("limits", "requests")},
        },
        "volumeMounts": {
            "type": "array",
            "items": {"type": "object", **STRICT, "required": ["name", "mountPath"], "properties": {"name": {"type": "string"}, "mountPath": {"type": "string"}, "readOnly": {"type": "boolean"}, "subPath": {"type": "string"}}},
        },
        "imagePullPolicy": {"enum": ["Always", "IfNotPresent", "Never"]},
    },
}
JOB = {
    "type": "object",
    **STRICT,
    "required": ["apiVersion", "kind", "metadata", "spec"],
    "properties": {
        "apiVersion": {"const": "batch/v1"},
        "kind": {"const": "Job"},
        "metadata": {
            "type": "object",
            "required": ["name"],
            "properties": {"name": {"type": "string", "pattern": "^[a-z0-9]([-a-z0-9]*[a-z0-9])?$", "maxLength": 63}, "labels": {"type": "object"}, "namespace": {"type": "string"}},
        },
        "spec": {
            "type": "object",
            **STRICT,
            "required": ["template"],
            "properties": {
                "completionMode": {"enum": ["NonIndexed", "Indexed"]},
                "completions": {"type": "integer", "minimum": 0},
                "parallelism": {"type": "integer", "minimum": 0},
                "backoffLimit": {"type": "integer", "minimum": 0},
                "activeDeadlineSeconds": {"type": "integer", "minimum": 1},
                "ttlSecondsAfterFinished": {"type": "integer", "minimum": 0},
                "template": {
                    "type": "object",
                    **STRICT,
                    "required": ["spec"],
                    "properties": {
                        "metadata": {"type": "object"},
                        "spec": {
                            "type": "object",
                            **STRICT,
                            "required": ["containers", "restartPolicy"],
                            "properties": {
                                "restartPolicy": {"enum": ["Never", "OnFailure"]},
                                "containers": {"type": "array", "minItems": 1, "items": CONTAINER},
                                "volumes": {
                                    "type": "array",
                                    "items": {
                                        "type": "object",
                                        "required": ["name"],
                                        "properties": {"name": {"type": "string"}, "persistentVolumeClaim": {"type": "object", **STRICT, "required": ["claimName"], "properties": {"claimName": {"type": "string"}, "readOnly": {"type": "boolean"}}}, "emptyDir": {"type": "object"}},
                                    },
                                },
                            },
                        },
                    },
                },
            },
            # The API server: an Indexed Job needs completions.
            "if": {"properties": {"completionMode": {"const": "Indexed"}}, "required": ["completionMode"]},
            "then": {"required": ["completions"]},
        },
    },
}


def main(paths):
    bad = 0
    for p in paths:
        with open(p) as f:
            docs = [d for d in yaml.safe_load_all(f) if d is not None]
        if not docs:
            print(f"{p}: no document", file=sys.stderr)
            bad += 1
        for d in docs:
            errs = sorted(jsonschema.Draft202012Validator(JOB).iter_errors(d), key=lambda e: list(e.path))
            for e in errs:
                print(f"{p}: {'.'.join(map(str, e.path)) or '(top)'}: {e.message}", file=sys.stderr)
            bad += len(errs)
            if not errs:
                print(f"{p}: a valid batch/v1 Job ({d['metadata']['name']}, completionMode {d['spec'].get('completionMode', 'NonIndexed')})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
