openapi: 3.1.0
info:
  title: idmatd
  version: 0.1.0
  summary: The central database of IDM-3D.Material 1.2 data sets.
  description: |
    idmatd stores IDM-3D.Material 1.2 material projects (materials, metamaterials, mappings,
    textures) and serves them over REST/JSON.

    ## Errors
    Every error is an RFC 9457 problem (`application/problem+json`). Where a field is at fault,
    `errors` lists each fault with where it is (`pointer` into the JSON body, or `header`,
    `query`, `path`, `method`), the `rule` it breaks and a `message`. Rule ids `R-…` of the
    IDM-3D spec are those of its requirements digest; the server's own rules are:

    | rule | meaning |
    |---|---|
    | R-API-ROUTE | no resource at this path |
    | R-API-METHOD | the method is not allowed on this resource (see `Allow`) |
    | R-API-BODY-SIZE | the request body is larger than the route allows (413) |

    ## Request ids
    Every response carries `X-Request-Id`; a client's own id (1 to 64 characters of
    `A-Za-z0-9._-`) is kept, any other is replaced. The access log records it.
  license:
    name: Proprietary
    identifier: LicenseRef-idmatd
servers:
  - url: http://127.0.0.1:8080
    description: a local `make run`
tags:
  - name: service
    description: Health, the API root and this document.
paths:
  /healthz:
    get:
      tags: [service]
      operationId: getHealth
      summary: Health check
      description: 200 when the database answers a query, 503 otherwise.
      security: []
      responses:
        '200':
          description: The service and its database work.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status:
                    type: string
                    const: ok
        '503':
          $ref: '#/components/responses/Unavailable'
        '4XX':
          $ref: '#/components/responses/Problem'
  /v1:
    get:
      tags: [service]
      operationId: getRoot
      summary: API root
      description: The service's name and version, and links to the entry points.
      security: []
      responses:
        '200':
          description: The API root.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Root'
        '4XX':
          $ref: '#/components/responses/Problem'
  /openapi.yaml:
    get:
      tags: [service]
      operationId: getOpenApi
      summary: This document
      security: []
      responses:
        '200':
          description: The OpenAPI 3.1 description of idmatd.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/yaml:
              schema:
                type: string
        '4XX':
          $ref: '#/components/responses/Problem'
components:
  headers:
    X-Request-Id:
      description: The id of this request, as in the access log.
      schema:
        type: string
        pattern: '^[A-Za-z0-9._-]{1,64}$'
  schemas:
    Root:
      type: object
      required: [name, version, links]
      properties:
        name:
          type: string
        version:
          type: string
        spec:
          type: string
        links:
          type: object
          additionalProperties:
            type: string
    Problem:
      type: object
      description: An RFC 9457 problem.
      required: [type, title, status]
      properties:
        type:
          type: string
          format: uri
          examples: ['urn:idmatd:problem:validation-failed']
        title:
          type: string
        status:
          type: integer
          minimum: 400
          maximum: 599
        detail:
          type: string
        instance:
          type: string
          description: The request path.
        request_id:
          type: string
        errors:
          type: array
          items:
            $ref: '#/components/schemas/ProblemError'
    ProblemError:
      type: object
      required: [rule, message]
      properties:
        rule:
          type: string
          examples: [R-PAR-1, R-API-BODY-SIZE]
        message:
          type: string
        pointer:
          type: string
          description: RFC 6901 JSON pointer into the request body.
        header:
          type: string
        query:
          type: string
        path:
          type: string
        method:
          type: string
  responses:
    Problem:
      description: |
        An error: 404 (R-API-ROUTE), 405 with `Allow` (R-API-METHOD), 413 (R-API-BODY-SIZE),
        or another 4xx/5xx problem.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unavailable:
      description: The service cannot answer now (database unreachable, out of memory).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
