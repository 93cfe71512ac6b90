# kubectl apply -k docker/k8s   (set the image to your registry's copy below)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs: {app.kubernetes.io/part-of: volseg}
resources:
  - configmap.yaml
  - redis.yaml
  - deployment.yaml
  - worker.yaml
  - service.yaml
  - hpa.yaml
images:
  - name: localhost/volseg
    newTag: latest
