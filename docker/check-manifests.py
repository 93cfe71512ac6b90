#!/usr/bin/env python3
"""Check docker/compose.yaml, docker/prometheus.yml and docker/k8s/*.yaml against
each other, the Dockerfile and the programs' flags. Parses every file (YAML
syntax) and fails on drift: a probe on a port the pod does not open, a $(VAR)
the ConfigMap lacks, a flag a program does not know, a user other than the
image's, a --store that names no Redis, client affinity (every front end serves
every job), an autoscaler on a metric the server does not export.
Usage: docker/check-manifests.py [PATH/TO/volseg-server [PATH/TO/volseg-worker]]
(with the binaries, the flags are checked against their --help)."""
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
kust = load_all("docker/k8s/kustomization.yaml")[0]
docs = {}
for r in kust["resources"]:
    check(os.path.exists(os.path.join(ROOT, "docker/k8s", r)), f"kustomization: no {r}")
    for d in load_all("docker/k8s/" + r):
        docs.setdefault(d["kind"], []).append(d)


def named(kind, name):
    found = [d for d in docs.get(kind, []) if d["metadata"]["name"] == name]
    check(found, f"no {kind} {name}")
    return found[0] if found else None


cm = docs["ConfigMap"][0]
dep = named("Deployment", "volseg-server")
wdep = named("Deployment", "volseg-worker")
workloads = docs.get("Deployment", []) + docs.get("StatefulSet", [])
refs = set()


def container_of(d):
    (c,) = d["spec"]["template"]["spec"]["containers"]
    return c


def check_volseg_pod(d):
    """What every volseg pod needs: the ConfigMap, the image's user, a read-only root, /tmp."""
    n = d["metadata"]["name"]
    pod, c = d["spec"]["template"]["spec"], container_of(d)
    check(d["spec"]["selector"]["matchLabels"].items() <= d["spec"]["template"]["metadata"]["labels"].items(),
          f"{n}: selector does not match the pod labels")
    for a in c["args"]:
        refs.update(re.findall(r"\$\((\w+)\)", a))
    check(any(e.get("configMapRef", {}).get("name") == cm["metadata"]["name"] for e in c.get("envFrom", [])),
          f"{n}: does not read the ConfigMap")
    sc, csc = pod.get("securityContext", {}), c.get("securityContext", {})
    check(sc.get("runAsNonRoot") is True and sc.get("runAsUser") == image_uid,
          f"{n}: runAsUser {sc.get('runAsUser')} is not the image's uid {image_uid}")
    check(csc.get("readOnlyRootFilesystem") is True, f"{n}: root filesystem is writable")
    check(any(v["mountPath"] == "/tmp" for v in c.get("volumeMounts", [])) and
          any("emptyDir" in v for v in pod.get("volumes", [])), f"{n}: no emptyDir on /tmp")
    for kind in ["requests", "limits"]:
        check({"cpu", "memory"} <= set(c.get("resources", {}).get(kind, {})), f"{n}: resources.{kind} incomplete")
    check("--store=$(VOLSEG_STORE)" in c["args"], f"{n}: not on the shared store (--store=$(VOLSEG_STORE))")


for d in [dep, wdep]:
    if d:
        check_volseg_pod(d)
check(refs <= set(cm["data"]), f"args use {sorted(refs - set(cm['data']))}, not in the ConfigMap")
check(set(cm["data"]) <= refs, f"ConfigMap keys {sorted(set(cm['data']) - refs)} are never passed")
check(all(isinstance(v, str) for v in cm["data"].values()), "ConfigMap values must be strings")

c = container_of(dep)
ports = {p["name"]: p["containerPort"] for p in c["ports"]}
check(set(ports.values()) <= exposed, f"Deployment ports {sorted(ports.values())} not all EXPOSEd {sorted(exposed)}")
listen = [a for a in c["args"] if a.startswith("--listen=")]
check(len(listen) == 1 and listen[0].endswith(":%d" % ports["grpc"]), "--listen does not use the grpc port")
check("--workers=0" in c["args"], "volseg-server pods are front ends (--workers=0); workers are volseg-worker pods")
for name in ["readinessProbe", "livenessProbe"]:
    probe = c.get(name, {})
    check("grpc" in probe and probe["grpc"]["port"] == ports["grpc"], f"{name}: not a gRPC probe on the grpc port")
wc = container_of(wdep)
check(wc.get("command") == ["volseg-worker"], "volseg-worker pods do not run volseg-worker")
check(not wc.get("ports"), "volseg-worker has no listener: no container ports")

# The store URL names the Redis Service (unless redis.yaml was dropped for an external Redis).
store_host = re.match(r"redis://([^:/]+)", cm["data"].get("VOLSEG_STORE", ""))
check(store_host, "VOLSEG_STORE is not redis://HOST:PORT")
if "redis.yaml" in kust["resources"] and store_host:
    check(any(s["metadata"]["name"] == store_host.group(1) for s in docs["Service"]),
          f"VOLSEG_STORE names {store_host.group(1)}, no such Service")

for svc in docs["Service"]:
    n = svc["metadata"]["name"]
    check(svc["spec"].get("sessionAffinity", "None") == "None", f"Service {n}: client affinity (any pod serves any job)")
    targets = [w for w in workloads if svc["spec"]["selector"].items() <= w["spec"]["template"]["metadata"]["labels"].items()]
    check(targets, f"Service {n}: selector matches no pod")
    for w in targets:
        wports = {p["name"] for p in container_of(w).get("ports", [])}
        for p in svc["spec"]["ports"]:
            check(p["targetPort"] in wports, f"Service {n}: targetPort {p['targetPort']} is not a container port")
    grpc_ports = [p for p in svc["spec"]["ports"] if p["name"] == "grpc"]
    check(not targets or targets[0] is not dep or (grpc_ports and grpc_ports[0].get("appProtocol") == "grpc"),
          f"Service {n}: grpc port without appProtocol")

metrics_src = open(os.path.join(ROOT, "server/src/metrics.cpp")).read()
for hpa in docs.get("HorizontalPodAutoscaler", []):
    check(hpa["spec"]["scaleTargetRef"]["name"] == "volseg-worker", "the autoscaler does not scale volseg-worker")
    for m_ in hpa["spec"]["metrics"]:
        name = m_.get("external", m_.get("pods", {})).get("metric", {}).get("name", "")
        check('"%s"' % name in metrics_src, f"autoscaler metric {name} is not one the server exports")

# ---- compose and Prometheus ----------------------------------------------------
compose = load_all("docker/compose.yaml")[0]
services = compose["services"]
fronts = [n for n, s in services.items() if s.get("image", "").startswith("localhost/volseg") and
          "volseg-worker" not in s.get("entrypoint", [])]
workers = [n for n, s in services.items() if "volseg-worker" in s.get("entrypoint", [])]
check(len(fronts) >= 2 and workers, f"compose: front ends {fronts}, workers {workers}: want two and some")
prom = load_all("docker/prometheus.yml")[0]
targets = [t for sc_ in prom["scrape_configs"] for s in sc_["static_configs"] for t in s["targets"]]
for n in fronts + workers:
    cmd = services[n]["command"]
    store = [a for a in cmd if a.startswith("--store=")]
    check(len(store) == 1 and re.match(r"--store=redis://([^:/]+)", store[0]) and
          re.match(r"--store=redis://([^:/]+)", store[0]).group(1) in services,
          f"compose: {n} is not on the compose Redis (--store=redis://SERVICE:PORT)")
for n in fronts:
    http = [a for a in services[n]["command"] if a.startswith("--http-listen=")]
    check(len(http) == 1, f"compose: {n} has no --http-listen for /metrics")
    if http:
        check("%s:%s" % (n, http[0].rsplit(":", 1)[1]) in targets, f"prometheus targets {targets} miss {n}")
check(any(v.split(":")[0] == "./prometheus.yml" for v in services["prometheus"]["volumes"]),
      "compose: prometheus.yml not mounted")

# ---- flags against the programs' --help ---------------------------------------------
def flags_of(args):
    return {flag_name(a) for a in args} - {None}


def known_flags(binary):
    help_text = subprocess.run([binary, "--help"], capture_output=True, text=True).stdout
    return set(re.findall(r"(--[a-z][a-z0-9-]*)", help_text))


server_flags = flags_of(c["args"] + [a for n in fronts for a in services[n]["command"]])
worker_flags = flags_of(wc["args"] + [a for n in workers for a in services[n]["command"]])
for i, (flags, prog) in enumerate([(server_flags, "volseg-server"), (worker_flags, "volseg-worker")]):
    if len(sys.argv) > i + 1:
        missing = flags - known_flags(sys.argv[i + 1])
        check(not missing, f"{prog} does not know {sorted(missing)}")

if errors:
    for e in errors:
        print("check-manifests: " + e, file=sys.stderr)
    sys.exit(1)
print(f"check-manifests: compose, prometheus and {sum(len(v) for v in docs.values())} k8s objects agree"
      + (" with " + " and ".join(sys.argv[1:]) if len(sys.argv) > 1 else ""))
