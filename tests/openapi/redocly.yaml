# Redocly lint rules for lucentd's generated OpenAPI document (tests/openapi/run_openapi_checks.sh).
# The recommended set, with every warning an error: the document must lint clean.
extends:
  - recommended-strict
