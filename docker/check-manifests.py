#!/usr/bin/env python3
"""Check docker/compose.yaml, docker/prometheus.yml and docker/k8s/*.yaml against
each other, the Dockerfile and volseg-server's flags. Parses every file (YAML
syntax) and fails on drift: a probe on a port the pod does not open, a $(VAR)
the ConfigMap lacks, a flag the server does not know, a user other than the
image's. Usage: docker/check-manifests.py [PATH/TO/volseg-server]
(with the binary, the flags are checked against its --help)."""
import os
import re
import subprocess
import sys

try:
    import yaml
except ImportError:
    sys.exit("check-manifests: python3-yaml is needed (apt-get install python3-yaml)")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
errors = []


def check(cond, message):
    if not cond:
        errors.append(message)


def load_all(rel):
    with open(os.path.join(ROOT, rel)) as f:
        return [d for d in yaml.safe_load_all(f) if d is not None]


def flag_name(arg):
    return arg.split("=", 1)[0] if arg.startswith("--") else None


# ---- Dockerfile: the user and ports the manifests must agree with ------------
dockerfile = open(os.path.join(ROOT, "docker/Dockerfile")).read()
m = re.search(r"^USER (\d+):(\d+)", dockerfile, re.M)
check(m, "Dockerfile: no numeric USER uid:gid")
image_uid = int(m.group(1)) if m else None
exposed = set()
for line in re.findall(r"^EXPOSE (.+)$", dockerfile, re.M):
    exposed.update(int(p) for p in line.split())
check(re.search(r"^HEALTHCHECK .*\n?.*volseg\", \"health", dockerfile, re.M),
      "Dockerfile: HEALTHCHECK does not run volseg health")

# ---- k8s ---------------------------------------------------------------------
docs = {}
for rel in ["docker/k8s/configmap.yaml", "docker/k8s/deployment.yaml", "docker/k8s/service.yaml"]:
    for d in load_all(rel):
        docs.setdefault(d["kind"], []).append(d)
kust = load_all("docker/k8s/kustomization.yaml")[0]
for r in kust["resources"]:
    check(os.path.exists(os.path.join(ROOT, "docker/k8s", r)), f"kustomization: no {r}")

cm = docs["ConfigMap"][0]
dep = docs["Deployment"][0]
pod = dep["spec"]["template"]["spec"]
check(dep["spec"]["selector"]["matchLabels"].items() <= dep["spec"]["template"]["metadata"]["labels"].items(),
      "Deployment: selector does not match the pod labels")
(c,) = pod["containers"]
ports = {p["name"]: p["containerPort"] for p in c["ports"]}
check(set(ports.values()) <= exposed, f"Deployment ports {sorted(ports.values())} not all EXPOSEd {sorted(exposed)}")

# Every $(VAR) in args comes from the ConfigMap the container reads, and every key is used.
refs = set()
for a in c["args"]:
    refs.update(re.findall(r"\$\((\w+)\)", a))
check(any(e.get("configMapRef", {}).get("name") == cm["metadata"]["name"] for e in c.get("envFrom", [])),
      "Deployment: does not read the ConfigMap")
check(refs <= set(cm["data"]), f"args use {sorted(refs - set(cm['data']))}, not in the ConfigMap")
check(set(cm["data"]) <= refs, f"ConfigMap keys {sorted(set(cm['data']) - refs)} are never passed")
check(all(isinstance(v, str) for v in cm["data"].values()), "ConfigMap values must be strings")

listen = [a for a in c["args"] if a.startswith("--listen=")]
check(len(listen) == 1 and listen[0].endswith(":%d" % ports["grpc"]), "--listen does not use the grpc port")
for name in ["readinessProbe", "livenessProbe"]:
    probe = c.get(name, {})
    check("grpc" in probe and probe["grpc"]["port"] == ports["grpc"], f"{name}: not a gRPC probe on the grpc port")
sc, csc = pod.get("securityContext", {}), c.get("securityContext", {})
check(sc.get("runAsNonRoot") is True and sc.get("runAsUser") == image_uid,
      f"runAsUser {sc.get('runAsUser')} is not the image's uid {image_uid}")
check(csc.get("readOnlyRootFilesystem") is True, "root filesystem is writable")
check(any(v["mountPath"] == "/tmp" for v in c.get("volumeMounts", [])) and
      any("emptyDir" in v for v in pod.get("volumes", [])), "no emptyDir on /tmp")
for kind in ["requests", "limits"]:
    check({"cpu", "memory"} <= set(c.get("resources", {}).get(kind, {})), f"resources.{kind} incomplete")

for svc in docs["Service"]:
    n = svc["metadata"]["name"]
    check(svc["spec"]["selector"].items() <= dep["spec"]["template"]["metadata"]["labels"].items(),
          f"Service {n}: selector matches no pod")
    for p in svc["spec"]["ports"]:
        check(p["targetPort"] in ports, f"Service {n}: targetPort {p['targetPort']} is not a container port")
    grpc_ports = [p for p in svc["spec"]["ports"] if p["name"] == "grpc"]
    check(grpc_ports and grpc_ports[0].get("appProtocol") == "grpc", f"Service {n}: grpc port without appProtocol")

# ---- compose and Prometheus ----------------------------------------------------
compose = load_all("docker/compose.yaml")[0]
server = compose["services"]["volseg-server"]
http = [a for a in server["command"] if a.startswith("--http-listen=")]
check(len(http) == 1, "compose: no --http-listen for /metrics")
http_port = http[0].rsplit(":", 1)[1] if http else None
prom = load_all("docker/prometheus.yml")[0]
targets = [t for sc_ in prom["scrape_configs"] for s in sc_["static_configs"] for t in s["targets"]]
check("volseg-server:%s" % http_port in targets, f"prometheus targets {targets} miss volseg-server:{http_port}")
check(any(v.split(":")[0] == "./prometheus.yml" for v in compose["services"]["prometheus"]["volumes"]),
      "compose: prometheus.yml not mounted")

# ---- flags against the server's --help ---------------------------------------------
flags = {flag_name(a) for a in c["args"] + server["command"]} - {None}
if len(sys.argv) > 1:
    help_text = subprocess.run([sys.argv[1], "--help"], capture_output=True, text=True).stdout
    known = set(re.findall(r"(--[a-z][a-z0-9-]*)", help_text))
    missing = flags - known
    check(not missing, f"volseg-server does not know {sorted(missing)}")

if errors:
    for e in errors:
        print("check-manifests: " + e, file=sys.stderr)
    sys.exit(1)
print(f"check-manifests: compose, prometheus and {sum(len(v) for v in docs.values())} k8s objects agree"
      + (" with " + sys.argv[1] if len(sys.argv) > 1 else ""))
