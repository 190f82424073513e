extends:
  - recommended-strict
rules:
  operation-4xx-response: error
  no-unused-components: error
  security-defined: off
