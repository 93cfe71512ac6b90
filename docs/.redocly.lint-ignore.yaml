# Probes and the metrics scrape answer 200 (or 503 for readiness): no 4xx to document.
openapi.yaml:
  operation-4xx-response:
    - '#/paths/~1healthz/get/responses'
    - '#/paths/~1readyz/get/responses'
    - '#/paths/~1metrics/get/responses'
