# docs/openapi.yaml is linted with Redocly's recommended rules as errors
# (scripts/lint-openapi.sh); .redocly.lint-ignore.yaml lists the deliberate exceptions.
extends:
  - recommended-strict
