
openapi: 3.1.0
info:
  title: idmatd
  version: 0.1.0
  summary: The central database of IDM-3D.Material 1.2 data sets.
  description: |
    idmatd stores IDM-3D.Material 1.2 material projects (materials, metamaterials, mappings,
    textures) and serves them over REST/JSON. The server enforces the spec on everything it
    stores: each must-rule a document breaks is an error, each should-rule a warning.

    ## Resources
    - `/v1/projects`: the projects, each a closed set of entities (R-ENT-1, R-ENT-2).
    - `/v1/projects/{project}/{materials|metamaterials|mappings|textures}/{name}`: one entity;
      its body is an entity document in the spec's vocabulary (PascalCase members, the
      components `Material`, `Metamaterial`, `Mapping`, `Texture` of
      `material-index.schema.json`), its answer an envelope (`MaterialEntity`, ...) with the
      document as stored.
    - `/v1/projects/{project}/index`: the whole project as one material index (R-IDX-1), read
      and replaced atomically. Its JSON Schema 2020-12 is `material-index.schema.json`.

    ## Names
    Project and entity names are 1 to 128 characters of `A-Z a-z 0-9 _ -` (R-NAME-1). Within
    a project no two entities, of any kind, may be equal ignoring case (R-NAME-2: the material
    `Oak` and the texture `oak` collide). Look-ups are case-tolerant (`/materials/OAK` finds
    `Oak`) and answers use the spelling the entity was created with; a replacement keeps it.
    References (`DiffuseMap`, `Mapping`, `Metamaterial`, ...) name an entity of the same
    project and of the right kind, also case-tolerantly, and are stored as written. An entity
    that is referenced cannot be deleted (409 with its `referrers`).

    ## Errors
    Every error is an RFC 9457 problem (`application/problem+json`). Where something is at
    fault, `errors` lists each fault with where it is (`pointer` into the JSON body, or
    `header`, `query`, `path`, `method`), the `rule` it breaks and a `message`. A document is
    checked completely: a 422 lists every rule it breaks at once (and the should-rules it
    breaks under `warnings`). Rule ids `R-…` of the IDM-3D spec are those of its requirements
    digest (`R-NAME-1`, `R-NAME-2`, `R-ENT-2`, `R-PAR-1`, `R-MAP-1`, `R-TAX-1`, `R-TEX-6`,
    `R-IDX-1` for the shape of a document, ...); the server's own rules are:

    | rule | status | meaning |
    |---|---|---|
    | R-API-ROUTE | 404 | no resource at this path |
    | R-API-METHOD | 405 | the method is not allowed on this resource (see `Allow`) |
    | R-API-BODY-SIZE | 413 | the request body is larger than the route allows: `--max-json-bytes` on JSON routes, nothing on the others. A declared `Content-Length` is refused before the body is read; a chunked body as soon as it grows past the limit |
    | R-API-JSON | 400 | the body is missing or is not JSON (the message gives line and column, the pointer the member being read) |
    | R-API-JSON-DEPTH | 422 | the body nests deeper than `--max-json-depth` |
    | R-API-JSON-UTF8 | 400 | a string or member name of the body is not valid UTF-8 (overlong forms, encoded surrogates, past U+10FFFF, cut short), or has a lone or mismatched `\u` surrogate escape |
    | R-API-JSON-NUL | 422 | a string or member name of the body contains U+0000, raw or as `\u0000` |
    | R-API-JSON-DUPLICATE | 422 | an object of the body names a member twice (I-JSON, RFC 7493); the pointer names the second |
    | R-API-JSON-NUMBER | 422 | a number of the body is beyond the finite doubles (`1e400`) |
    | R-API-JSON-NODES | 413 | the body has more values (objects, arrays, scalars) than `--max-json-nodes` (default 1 000 000); the pointer names the value being read when the limit was reached |
    | R-API-ENTITY-SIZE | 413 | a document to be stored is larger than `--max-entity-bytes` (default 1 MiB) as the server stores it (compact JSON, without Name); the pointer names the entity (`""` for an entity PUT or PATCH, `/Materials/12` or `/Extensions` in an index) |
    | R-API-PROJECT-SIZE | 507 | the write would take the project's stored documents past `--max-project-bytes` (default 256 MiB); nothing was changed. Unlike a full disk (507 with `Retry-After`) it does not pass by waiting: delete or shrink entities first. A write that makes an over-limit project smaller is let through |
    | R-API-PATH | 400 | the path contains `%00`, which would cut a name at the NUL |
    | R-API-FRAMING | 400 | the message framing is ambiguous and the connection is closed: `Content-Length` with `Transfer-Encoding`, differing `Content-Length`s, a `Transfer-Encoding` other than one `chunked`, HTTP/1.1 without `Host` or with two, two `Authorization` headers |
    | R-API-URI-LENGTH | 414 | the request target is longer than 8192 bytes or has more than 64 query arguments; the connection is closed |
    | R-API-HEADER-SIZE | 431 | a header field (name and value) is longer than 8192 bytes, or the head's fields add up to more than 32768; the error names the longest field and the connection is closed |
    | R-API-NAME-LENGTH | 422 | a name (Name, a reference, a project) is longer than 128 characters |
    | R-API-MEDIA-TYPE | 415 | the `Content-Type` is not `application/json` or another `+json` type, or names a `charset` other than `utf-8` (JSON is UTF-8). Note that `curl -d` sends `application/x-www-form-urlencoded`: use `curl --json` or `-H 'Content-Type: application/json'`. On every route that takes a body, a `Content-Encoding` other than `identity` (no body is decoded; the error names `Content-Encoding`) |
    | R-API-QUERY | 400 | a query parameter is invalid: `limit` outside 1..1000, a `cursor` this server did not give out, a `since` that is not a whole number of 0 or more, a search filter of `GET /v1/materials` outside its values (the error names it), a `q` that cannot be part of a name, any argument with `%00` |
    | R-API-NOT-FOUND | 404 | no project or entity of that name (and kind) |
    | R-API-SINCE | 410 | `GET …/changes?since=` names a revision that can no longer be answered completely: deletions after it were pruned (`--tombstone-days`), or it is beyond the project's revision (the project was deleted and made again). Reload the index |
    | R-API-PRECONDITION | 412 | `If-Match` names no current ETag of the resource, or `If-None-Match: *` on a resource that exists |
    | R-API-SCHEMA | 422 | a project or token description has an unknown member or a member of the wrong type |
    | R-API-AUTH | 401, 400 | the route needs a token and none, an unknown, expired or revoked one was sent (401 with `WWW-Authenticate`); a token in the query string (400) |
    | R-API-IMAGE-SIZE | 422 | an uploaded image has more pixels than `--max-image-pixels` or a longer side than `--max-image-edge` (refused before it is decoded) |
    | R-API-RANGE | 416 | the `Range` of an image download lies outside the file |
    | R-API-VERSION | 404 | the `?v=` of an image URL is not the image's current version (it was replaced, or its derivative settings changed) |
    | R-API-IMAGE-SCANS | 422 | a progressive JPEG has more scans than the server decodes (100): save it as baseline |
    | R-API-IMAGE-METADATA | 422 | an uploaded image has more than 1024 chunks (PNG, WebP) or marker segments (JPEG) before its pixels: save it without its metadata. Other metadata (text, EXIF, XMP) is never read, and an embedded colour profile over 1 MiB is removed as unusable (an R-TEX-3 warning) |
    | R-API-SCOPE | 403 | the token lacks the scope, or is bound to another project |

    A GET, HEAD or DELETE of a name in the path that is not a valid name is answered 404 with
    rule R-NAME-1; a PUT to one (entity or image file) 422 R-NAME-1. A path holding `%00` is
    answered 400. Nothing by
    that name can exist. When the database is busy or the server is out of memory the answer
    is 503 with `Retry-After`; so is a JSON body of 64 KiB or more when every worker that
    parses large bodies (`--max-parses`) is busy and `--parse-queue` of them wait already, and
    a write (PUT, PATCH, POST, DELETE) when `--write-queue` writes wait for the `--max-writes`
    write workers already.

    Writes are durable when answered: the writes that arrive together are committed together
    (one transaction, one fsync; each keeps its own revision and its own answer, and one that
    fails, with 412 for instance, fails alone), and each is answered only after that commit.
    When the database cannot write (an I/O error, a failed commit) every write of that commit
    is answered 503 with `Retry-After` and none of them is kept.

    ## JSON
    Bodies are UTF-8 JSON (RFC 8259) read strictly: no U+0000 in strings or member names
    (422 R-API-JSON-NUL), no invalid UTF-8 or lone surrogate escapes (400 R-API-JSON-UTF8), no
    member given twice (422 R-API-JSON-DUPLICATE), every number a finite double (422
    R-API-JSON-NUMBER). Answers print every number in the shortest form that reads back as
    the same double (`0.1`, not `0.10000000000000001`).

    ## Versions: ETag, If-Match, If-None-Match
    Every write in a project raises the project's revision, and the entity written takes that
    revision as its own. GET answers carry a strong `ETag` (the project's, the index's, an
    entity's); `If-None-Match` with it answers 304. `If-Match` on PUT, PATCH and DELETE makes
    the write conditional (412 when the resource changed); `If-None-Match: *` on an entity PUT
    makes it create-only. PUT is create-or-replace and idempotent, so bulk scripts can retry.

    ## Lists
    Lists are pages in name order (case-insensitive): `?limit=` (1 to 1000, default 100) and
    the opaque `cursor` of the `next` link, which is `null` on the last page. Entity lists take
    `?q=`, a case-insensitive part of the name.

    ## Access
    Every route has an access level (`security` below): public (the service routes and the
    project list); read a project, which needs no token for a public project; write a
    project; or server administration (creating and deleting projects, tokens). Tokens are
    sent as `Authorization: Bearer idmat_…`, never in the query string (400 R-API-AUTH). A
    token has a scope, `read`, `write` (includes read) or `admin`, and is bound to one project
    or to all; or the scope `metrics`, bound to no project, which reads `GET /metrics` (as
    admin may) and nothing else: a Prometheus scraper holds no right to any project. A missing, unknown, expired or revoked token where one is needed is answered
    401 with a Bearer challenge (R-API-AUTH), a token without the scope 403
    `insufficient_scope` (R-API-SCOPE). A private project is answered 404 to whoever may not
    read it, exactly like one that does not exist.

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
  - name: projects
    description: Material projects (R-ENT-1), each a closed set of entities.
  - name: index
    description: A whole project as one material index (R-IDX-1).
  - name: materials
    description: Materials (R-PAR).
  - name: metamaterials
    description: Metamaterials (R-META), values shared by many materials.
  - name: mappings
    description: Mappings (R-MAP).
  - name: textures
    description: Textures (R-TEX).
  - name: datasets
    description: Whole data sets as archives (index JSON + `.tex` folders), in and out.
  - name: tokens
    description: Bearer tokens, for administrators.
  - name: catalog
    description: |
      The web catalog: static pages built into the binary that browse, search, preview and
      upload through this API alone. Outside the data model: no token is needed to load them
      (what they show is asked of the API with the visitor's token, from session storage).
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
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status:
                    type: string
                    const: ok
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [service]
      operationId: headHealth
      summary: Health check, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      responses:
        '200':
          description: The service and its database work.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [service]
      operationId: optionsHealth
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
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
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [service]
      operationId: headRoot
      summary: API root, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      responses:
        '200':
          description: The API root.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [service]
      operationId: optionsRoot
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /material-index.schema.json:
    get:
      tags: [service]
      operationId: getIndexSchema
      summary: The JSON Schema of the material index
      description: |
        JSON Schema 2020-12 of what `GET …/index` answers and `PUT …/index` takes, in the
        spec's vocabulary; the `$ref`s of this document point at it.
      security: []
      responses:
        '200':
          description: The schema.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
          content:
            application/schema+json:
              schema:
                type: object
                description: A JSON Schema 2020-12 document.
                additionalProperties: true
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [service]
      operationId: headIndexSchema
      summary: The JSON Schema of the material index, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      responses:
        '200':
          description: The schema.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [service]
      operationId: optionsIndexSchema
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /metrics:
    get:
      tags: [service]
      operationId: getMetrics
      summary: Counters for monitoring
      description: |
        Prometheus text exposition format 0.0.4 (`Content-Type: text/plain; version=0.0.4;
        charset=utf-8`, `Cache-Control: no-store`): every family with `# HELP` and `# TYPE`,
        counters named `…_total`, counted since the server started. Needs a token of scope
        `metrics` (made for a scraper: it can read nothing else) or `admin`, bound to no
        project; anonymous 401, any other token 403.

        Requests are labelled by `method` and `route`, the route pattern of the table below
        (`/v1/projects/{project}/materials/{name}`, never the path asked for, so the series are
        bounded), `route="unmatched"` (with `method=""`) for requests no route took (404, 405,
        and what is refused before routing), and by `status`. HEAD counts with its GET route.

        | metric | type | what |
        |---|---|---|
        | `idmatd_http_requests_total{method,route,status}` | counter | requests answered |
        | `idmatd_http_requests_unanswered_total{method,route}` | counter | requests that ended without an answer (the client closed first) |
        | `idmatd_http_request_duration_seconds{method,route}` | histogram | time from the request line to the answer sent; buckets 0.5 ms to 120 s (`_bucket{le}` cumulative, `_sum`, `_count`) |
        | `idmatd_http_requests_in_flight` | gauge | requests begun and not yet completed |
        | `idmatd_http_connections_open` | gauge | open client connections |
        | `idmatd_http_slow_closed_total` | counter | connections closed for a slow head or body |
        | `idmatd_derive_computed_total` | counter | derivatives computed and stored |
        | `idmatd_derive_cache_hits_total` | counter | derivative requests answered from the cache (a 304 is not counted) |
        | `idmatd_derive_cache_misses_total` | counter | derivative requests that found none cached and waited for one (computed or joined) |
        | `idmatd_derive_joined_total` | counter | requests that joined a computation of the same derivative in progress (single flight): N requests at once for a missing derivative count 1 computed and N-1 joined |
        | `idmatd_derive_rejected_total` | counter | requests answered 503 because the derivative queue (`--derive-queue`) was full, or the server was stopping |
        | `idmatd_derive_failed_total` | counter | derivative computations that failed (a sheen with alpha asked for as JPEG, an unreadable source) |
        | `idmatd_derive_evicted_total`, `idmatd_derive_evicted_bytes_total` | counter | derivatives (and their bytes) evicted from the cache, least recently used first |
        | `idmatd_derive_queued` | gauge | derivative jobs waiting for a worker now (the queue depth) |
        | `idmatd_derive_running` | gauge | derivative jobs being computed now (at most `--derive-workers`) |
        | `idmatd_derive_lease_waits_total` | counter | derivative jobs that found another node of the same store making their derivative (its lease `derive:KEY` held) and waited for it |
        | `idmatd_derive_waited_total` | counter | of those, the jobs answered by the derivative the other node made; a job whose holder died (its lease expired without a row) makes it itself and counts in `idmatd_derive_computed_total` |
        | `idmatd_derive_wait_timeouts_total` | counter | jobs that gave up waiting for another node (after `--lease-ttl` plus `--connection-timeout`; answered 503 with Retry-After) |
        | `idmatd_leases_held` | gauge | leases this node holds now (derivatives being made, a gc pass) |
        | `idmatd_leases_lost_total` | counter | renewals that found their lease taken over by another node (renewed too late: that work may be done twice, never wrongly) |
        | `idmatd_derive_cache_entries`, `idmatd_derive_cache_bytes` | gauge | derivatives cached and the bytes of their blobs |
        | `idmatd_upload_decodes_total` | counter | uploads handed to an upload worker (decode, checks, store) |
        | `idmatd_upload_decodes_rejected_total` | counter | uploads answered 503: the queue (`--upload-queue`) full, or no worker within `--decode-wait` |
        | `idmatd_upload_decodes_queued` | gauge | received uploads waiting for an upload worker now |
        | `idmatd_upload_decodes_running` | gauge | uploads being decoded, checked and stored now (at most `--max-decodes`) |
        | `idmatd_json_parses_total`, `…_rejected_total`, `…_queued`, `…_running` | | the same for JSON bodies of 64 KiB or more (`--max-parses`, `--parse-queue`) |
        | `idmatd_imports_started_total`, `…_succeeded_total`, `…_failed_total` | counter | data-set imports (PUT …/dataset, with or without `?async=1`) begun, committed, ended without a commit |
        | `idmatd_imports_in_progress` | gauge | imports running now |
        | `idmatd_imports_entries_total`, `idmatd_imports_bytes_total` | counter | archive entries and archive bytes of the committed imports |
        | `idmatd_db_bytes`, `idmatd_db_wal_bytes` | gauge | the database file and its write-ahead log (this and the blob and derivative-cache sizes are read at most every 10 s: a scan of the blob rows) |
        | `idmatd_blobs`, `idmatd_blob_bytes` | gauge | blobs in the blob store (images and derivatives) and their bytes |
        | `idmatd_s3_requests_total`, `idmatd_s3_errors_total` | counter | with `--blobs s3://…` only: requests of the blob store to S3 (PUT, GET, HEAD, DELETE, list) and those that failed (no answer, refused, 5xx; a missing object is not a failure) |
        | `idmatd_blob_cache_hits_total`, `idmatd_blob_cache_misses_total` | counter | with `--blobs s3://…` only: blob reads served from the local cache of objects, and those that fetched the object from S3 |
        | `idmatd_blob_cache_bytes` | gauge | with `--blobs s3://…` only: bytes of the local cache of objects (bounded by `--blob-cache`) |
        | `idmatd_blob_fetches_total`, `…_rejected_total`, `…_queued`, `…_running` | | with `--blobs s3://…` only: GETs whose blob was not in the local cache, handed to a fetch worker (16) so that no HTTP thread waits for S3 |
        | `idmatd_writes_total`, `…_rejected_total`, `…_queued`, `…_running` | | the same for the other writing requests, PUT, PATCH, POST and DELETE (`--max-writes`, `--write-queue`) |
        | `idmatd_db_commits_total` | counter | database transactions committed, one fsync each; the writes that waited while one committed go into the next (group commit) |
        | `idmatd_db_committed_writes_total` | counter | writes committed in them: over `idmatd_db_commits_total`, the writes per fsync |
        | `idmatd_db_failed_commits_total` | counter | transactions that failed (their COMMIT or the file system), failing every write in them |
        | `idmatd_db_commit_writes_max` | gauge | the most writes one commit held |
        | `idmatd_dataset_exports_total`, `…_rejected_total`, `…_queued`, `…_running` | | the same for GET …/dataset: exports started on an export worker, refused with 503 (every worker busy; `…_queued` is always 0: none waits), being made now (at most `--max-exports`) |
      security:
        - bearerAuth: [metrics]
        - bearerAuth: [admin]
      responses:
        '200':
          description: The counters.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
          content:
            text/plain:
              schema:
                type: string
              example: |
                # HELP idmatd_http_requests_total Requests answered, by route and status.
                # TYPE idmatd_http_requests_total counter
                idmatd_http_requests_total{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}",status="200"} 41
                idmatd_http_requests_total{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}",status="304"} 9
                # HELP idmatd_http_request_duration_seconds Time from a request's first line to its completion.
                # TYPE idmatd_http_request_duration_seconds histogram
                idmatd_http_request_duration_seconds_bucket{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}",le="0.0005"} 30
                idmatd_http_request_duration_seconds_bucket{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}",le="0.001"} 45
                idmatd_http_request_duration_seconds_bucket{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}",le="+Inf"} 50
                idmatd_http_request_duration_seconds_sum{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}"} 0.412
                idmatd_http_request_duration_seconds_count{method="GET",route="/v1/projects/{project}/textures/{name}/images/{file}"} 50
                # HELP idmatd_derive_computed_total Derivatives computed and stored.
                # TYPE idmatd_derive_computed_total counter
                idmatd_derive_computed_total 3
                # HELP idmatd_derive_cache_hits_total Derivative requests served from the cache.
                # TYPE idmatd_derive_cache_hits_total counter
                idmatd_derive_cache_hits_total 41
                # HELP idmatd_derive_joined_total Requests that joined a computation in progress (single flight).
                # TYPE idmatd_derive_joined_total counter
                idmatd_derive_joined_total 7
                # HELP idmatd_derive_rejected_total Requests refused because the queue was full.
                # TYPE idmatd_derive_rejected_total counter
                idmatd_derive_rejected_total 0
                # HELP idmatd_derive_failed_total Derivative computations that failed.
                # TYPE idmatd_derive_failed_total counter
                idmatd_derive_failed_total 0
                # HELP idmatd_derive_queued Derivative jobs waiting for a worker.
                # TYPE idmatd_derive_queued gauge
                idmatd_derive_queued 0
                # HELP idmatd_derive_running Derivative jobs being computed.
                # TYPE idmatd_derive_running gauge
                idmatd_derive_running 1
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [service]
      operationId: headMetrics
      summary: Counters for monitoring, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - bearerAuth: [admin]
      responses:
        '200':
          description: The counters.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [service]
      operationId: optionsMetrics
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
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
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
          content:
            application/yaml:
              schema:
                type: string
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [service]
      operationId: headOpenApi
      summary: This document, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      responses:
        '200':
          description: The OpenAPI 3.1 description of idmatd.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [service]
      operationId: optionsOpenApi
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /:
    get:
      tags: [catalog]
      operationId: getCatalog
      summary: The web catalog
      description: |
        The catalog's page (HTML). Its views are chosen by the URL's fragment
        (`#/p/{project}`, `#/p/{project}/m/{material}`, `#/search?...`), so this one page
        serves them all. Revalidated on every use (`Cache-Control: public, no-cache`, strong
        ETag). 404 R-API-ROUTE when idmatd was built without the catalog (`-DIDMAT_CATALOG=OFF`).
      security: []
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The file.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Content-Security-Policy:
              description: "`default-src 'self'` and the like: the page loads only this server's resources and runs no inline script."
              required: true
              schema:
                type: string
          content:
            text/html:
              schema:
                type: string
        '304':
          $ref: '#/components/responses/CatalogNotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [catalog]
      operationId: headCatalog
      summary: The web catalog, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The file's headers.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Content-Security-Policy:
              description: "`default-src 'self'` and the like: the page loads only this server's resources and runs no inline script."
              required: true
              schema:
                type: string
        '304':
          $ref: '#/components/responses/CatalogNotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [catalog]
      operationId: optionsCatalog
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /catalog/{asset}:
    parameters:
      - name: asset
        in: path
        required: true
        description: A file of the catalog's bundle (`app.js`, `app.css`, `favicon.svg`, `index.html`); looked up in the built-in table, never a path on disk.
        schema:
          type: string
          examples: [app.js]
    get:
      tags: [catalog]
      operationId: getCatalogAsset
      summary: A file of the web catalog
      description: |
        The catalog's script (one ES module bundled at build time, three.js included), style
        sheet and icon, from memory, with their type, a strong ETag and the same
        Content-Security-Policy; 404 R-API-ROUTE for a name the bundle does not have.
      security: []
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The file.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Content-Security-Policy:
              description: "`default-src 'self'` and the like: the page loads only this server's resources and runs no inline script."
              required: true
              schema:
                type: string
          content:
            text/javascript:
              schema:
                type: string
            text/css:
              schema:
                type: string
            image/svg+xml:
              schema:
                type: string
            text/html:
              schema:
                type: string
        '304':
          $ref: '#/components/responses/CatalogNotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '404':
          $ref: '#/components/responses/NotFound'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [catalog]
      operationId: headCatalogAsset
      summary: A file of the web catalog, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The file's headers.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Content-Security-Policy:
              description: "`default-src 'self'` and the like: the page loads only this server's resources and runs no inline script."
              required: true
              schema:
                type: string
        '304':
          $ref: '#/components/responses/CatalogNotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [catalog]
      operationId: optionsCatalogAsset
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/materials:
    get:
      tags: [materials]
      operationId: searchMaterials
      summary: Search the materials of every project the caller may read
      description: |
        Materials of the public projects, and with a token those of its project (a token for
        every project: all), that match every filter given. The filters work on what the
        server derives from each material and its metamaterial: the effective taxonomy (the
        material's own Taxonomy, else its metamaterial's, with the class's defaults for
        properties not given: a `rou_max=0.5` finds a wood without `rou`), its profile and its
        map parameters. Hits come in a stable order, the order in which the materials were
        first stored (a replaced material keeps its place); `q` filters and does not reorder.
        Pages continue after the last hit of the previous one (follow `next`), so materials
        stored meanwhile come at the end and none is repeated. Every bad value is 400
        R-API-QUERY naming the parameter.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/SearchQ'
        - $ref: '#/components/parameters/SearchClass'
        - $ref: '#/components/parameters/SearchMat'
        - $ref: '#/components/parameters/SearchCoa'
        - $ref: '#/components/parameters/TaxRouMin'
        - $ref: '#/components/parameters/TaxRouMax'
        - $ref: '#/components/parameters/TaxBriMin'
        - $ref: '#/components/parameters/TaxBriMax'
        - $ref: '#/components/parameters/TaxConMin'
        - $ref: '#/components/parameters/TaxConMax'
        - $ref: '#/components/parameters/TaxFreMin'
        - $ref: '#/components/parameters/TaxFreMax'
        - $ref: '#/components/parameters/TaxRefMin'
        - $ref: '#/components/parameters/TaxRefMax'
        - $ref: '#/components/parameters/SearchProfile'
        - $ref: '#/components/parameters/SearchHasMap'
        - $ref: '#/components/parameters/SearchProject'
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of hits.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SearchPage'
              example:
                items:
                  - project: Demo
                    name: OakNatural
                    revision: 7
                    profile: pbr
                    class: wood
                    taxonomy: {mat: oak, coa: oi, rou: 0.3, bri: 0.5, con: 0.5}
                    maps: [diffuse, normals]
                    links:
                      self: /v1/projects/Demo/materials/OakNatural
                      thumbnail: /v1/projects/Demo/textures/OakGrain/images/diffuse_low
                next: /v1/materials?q=oak&limit=1&cursor=Nw
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [materials]
      operationId: headSearchMaterials
      summary: Search the materials, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/SearchQ'
        - $ref: '#/components/parameters/SearchClass'
        - $ref: '#/components/parameters/SearchMat'
        - $ref: '#/components/parameters/SearchCoa'
        - $ref: '#/components/parameters/TaxRouMin'
        - $ref: '#/components/parameters/TaxRouMax'
        - $ref: '#/components/parameters/TaxBriMin'
        - $ref: '#/components/parameters/TaxBriMax'
        - $ref: '#/components/parameters/TaxConMin'
        - $ref: '#/components/parameters/TaxConMax'
        - $ref: '#/components/parameters/TaxFreMin'
        - $ref: '#/components/parameters/TaxFreMax'
        - $ref: '#/components/parameters/TaxRefMin'
        - $ref: '#/components/parameters/TaxRefMax'
        - $ref: '#/components/parameters/SearchProfile'
        - $ref: '#/components/parameters/SearchHasMap'
        - $ref: '#/components/parameters/SearchProject'
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of hits.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [materials]
      operationId: optionsSearchMaterials
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects:
    get:
      tags: [projects]
      operationId: listProjects
      summary: List the projects
      description: A page of projects in name order; follow `next` for the rest.
      security: []
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of projects.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ProjectPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    post:
      tags: [projects]
      operationId: createProject
      summary: Create a project
      description: |
        Creates an empty project. Its Name follows R-NAME-1 and must differ, ignoring case,
        from every other project's (409 R-NAME-2); it cannot change later.
      security:
        - bearerAuth: [admin]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ProjectCreate'
            examples:
              demo:
                value: {Name: Demo, Title: Demo fabrics, Visibility: public}
      responses:
        '201':
          description: The project was created.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Location:
              $ref: '#/components/headers/Location'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Project'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [projects]
      operationId: headListProjects
      summary: List the projects, headers only
      description: 'The GET without its body: the same status and headers.'
      security: []
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of projects.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [projects]
      operationId: optionsListProjects
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [projects]
      operationId: getProject
      summary: Read a project
      description: The project with its entity counts and links.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The project.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Project'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    patch:
      tags: [projects]
      operationId: patchProject
      summary: Change a project's Title or Visibility
      description: |
        A JSON merge patch (RFC 7396) of Title and Visibility; `null` removes a member, which
        sets it to its default ("" and public). The Name cannot change (422 R-API-SCHEMA).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        required: true
        content:
          application/merge-patch+json:
            schema:
              $ref: '#/components/schemas/ProjectPatch'
          application/json:
            schema:
              $ref: '#/components/schemas/ProjectPatch'
      responses:
        '200':
          description: The project as changed.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Project'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [projects]
      operationId: deleteProject
      summary: Delete a project and everything in it
      description: Removes the project with all its entities, in one transaction.
      security:
        - bearerAuth: [admin]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [projects]
      operationId: headProject
      summary: Read a project, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/ImageVersion'
      responses:
        '200':
          description: The project.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [projects]
      operationId: optionsProject
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/index:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [index]
      operationId: getIndex
      summary: Read the whole project as a material index
      description: |
        Version, Project and all four arrays (empty ones too), each sorted by name ignoring
        case, every entity with its Name in the stored spelling; the index's Extensions when
        the last PUT had them. The ETag is the project's revision: a GET of an unchanged
        project with `If-None-Match` costs a 304. The answer is streamed (chunked), a page of
        entities at a time; should the project change while it is being sent, the answer is
        cut off (the connection closed before the last chunk) rather than mix two revisions:
        GET it again.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The material index.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Idmat-Revision:
              $ref: '#/components/headers/Idmat-Revision'
          content:
            application/json:
              schema:
                $ref: './material-index.schema.json#/$defs/MaterialIndex'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    put:
      tags: [index]
      operationId: putIndex
      summary: Replace every entity of the project
      description: |
        Replaces the project's entities with the index's, atomically. The whole document is
        validated first: each entity (R-PAR, R-MAP, R-TAX, R-TEX, R-IDX-1), unique names
        across all kinds (R-NAME-2) and closed references (R-ENT-2). On any error nothing
        changes and every error is reported at once with its JSON pointer
        (`/Materials/12/DiffuseMap`). `Project` is optional; when given it must be this
        project's name. An entity whose name and kind stay is updated in place and keeps its
        revision (and ETag) when its document did not change; entities not in the index are
        deleted. The index is checked as PUTs of its entities are, AlphaMap without effective
        Overlay true included (422).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: './material-index.schema.json#/$defs/MaterialIndex'
            examples:
              small:
                value:
                  Version: '1.2'
                  Project: Demo
                  Materials:
                    - Name: Oak
                      Diffuse: {Red: 0.5, Green: 0.35, Blue: 0.2}
                      DiffuseMap: OakGrain
                      Metamaterial: Wood
                  Metamaterials:
                    - Name: Wood
                      Taxonomy: {mat: oak, coa: oi}
                  Mappings:
                    - Name: Plank
                      ScaleS: 2
                  Textures:
                    - Name: OakGrain
                      Mapping: Plank
      responses:
        '200':
          description: The project's entities are now the index's.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/IndexResult'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [index]
      operationId: headIndex
      summary: Read the whole project as a material index, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The material index.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
            Idmat-Revision:
              $ref: '#/components/headers/Idmat-Revision'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [index]
      operationId: optionsIndex
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/dataset:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [datasets]
      operationId: getDataset
      summary: Download the whole project as a data-set zip
      description: |
        `curl -o acme.zip …/v1/projects/acme/dataset`. A zip of `index.json` (the index as GET
        …/index gives it) and `<Texture>.tex/<file>` for every stored image, in the layout PUT
        …/dataset takes: export, import into another project and export again gives the same
        index and the same image bytes. Made by an export worker (`--max-exports`, default 2)
        and streamed (chunked) as it is written, one entry at a time, at most 256 KiB ahead of
        the client; every entry carries the same time, so one data set gives the same bytes
        (`idmatd export` offline writes the same). A project written to during its export
        cuts the download off (the connection closes): never a zip of two revisions.

        Without `res` and `format`: the stored images as stored. With either, derivatives are
        included: for every map of a texture that has a stored image, every chosen resolution
        once (a data set holds one image per map and resolution, R-TEX-5), with exactly the
        bytes GET …/textures/{texture}/images/`<map>_<res>.<ext>` answers: the stored image
        when it is that one, else the derivative, made once by the derivative workers
        (single flight) and kept in their cache, so the next export or GET does not compute it
        again. A map without any stored image is left out (its GET is 404: nothing to make it
        from), and so is a derivative that cannot be made in the format (its GET is 422).
        Entries: `index.json`, then the textures by name, each by map and resolution (low,
        std, high).
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - name: res
          in: query
          description: |
            Comma-separated resolutions (low, std, high), each included for every map that has
            a stored image, derived where it was not uploaded. Absent: the resolutions stored
            for each map. A word that is none of them is 400 R-API-QUERY.
          schema:
            type: string
            examples: ['low,std']
        - name: format
          in: query
          description: |
            One format (jpg, png, webp; jpeg for jpg) every chosen image is in, converted
            where it was not uploaded so. Absent: the stored image of each resolution, else the
            derivative in its source's format (as GET …/images/`<map>_<res>` answers without
            Accept). A list or another word is 400 R-API-QUERY: two formats of one resolution
            would not be a data set.
          schema:
            type: string
            enum: [jpg, jpeg, png, webp]
            examples: [webp]
      responses:
        '200':
          description: The data set as a zip.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Content-Disposition:
              description: '`attachment; filename="<project>.zip"`'
              schema:
                type: string
          content:
            application/zip:
              schema:
                type: string
                contentMediaType: application/zip
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          description: |
            Every export worker (`--max-exports`) is making another export: refused from the
            request line, before any work, with Retry-After (seconds). Also while the server
            shuts down.
          headers:
            Retry-After:
              $ref: '#/components/headers/Retry-After'
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    put:
      tags: [datasets]
      operationId: putDataset
      summary: Import a whole data set from an archive
      description: |
        `curl -T acme.zip -H "Authorization: Bearer …" …/v1/projects/acme/dataset`. The body is a
        zip (read through its central directory), a tar or a gzip-compressed tar, at most
        `--max-upload-bytes`, streamed to a temporary file in the data directory. It holds one
        index JSON at its root (any `*.json`; R-API-ARCHIVE-INDEX) and
        `<Name>.tex/<map>_<res>.<ext>` files; one folder wrapping everything is accepted. An
        OpenConfiguration document (`materials`) is converted into an index, every conversion a
        warning. Hostile archives (links, `..`, absolute paths, devices, duplicate names, more
        than `--max-archive-entries` entries, more than `--max-archive-bytes` expanded (413),
        an expansion ratio over `--max-archive-ratio`) are refused from their headers, before
        anything is written.

        All or nothing: the index is validated as PUT …/index validates it, every `.tex` folder
        must name a Texture of it, every file name must be the spec's, and every image is
        checked as an upload is; on any error nothing changes and every problem is listed with
        its archive `entry` and rule id. An image whose SHA-256 equals the stored one is not
        decoded again; sending the same archive again changes nothing, not even a revision.
        `?async=1` answers 202 at once, with the import's progress at the Location.
      security:
        - bearerAuth: [write]
      parameters:
        - name: mode
          in: query
          description: |
            `replace` (default): the project becomes exactly the data set. `merge`: the data
            set's entities and images are created or replaced, the project's others kept.
          schema:
            type: string
            enum: [replace, merge]
        - name: async
          in: query
          description: '`1`: answer 202 at once; GET the Location for progress and the report.'
          schema:
            type: string
            enum: ['0', '1']
      requestBody:
        required: true
        content:
          application/zip:
            schema:
              type: string
              contentMediaType: application/zip
          application/x-tar:
            schema:
              type: string
              contentMediaType: application/x-tar
          application/gzip:
            schema:
              type: string
              contentMediaType: application/gzip
          application/octet-stream:
            schema:
              type: string
              contentMediaType: application/octet-stream
      responses:
        '200':
          description: The data set was imported; the report.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/DatasetReport'
        '202':
          description: The import was queued (`?async=1`); Location is its progress record.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Location:
              $ref: '#/components/headers/Location'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImportRecord'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/DatasetInvalid'
        '500':
          $ref: '#/components/responses/DatasetFailed'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
  /v1/projects/{project}/imports/{id}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - name: id
        in: path
        required: true
        description: The import's id, from the Location of PUT …/dataset?async=1.
        schema:
          type: string
    get:
      tags: [datasets]
      operationId: getImport
      summary: The progress and outcome of an asynchronous import
      description: |
        `state` is queued, running, done (with `report`) or failed (with `problem`);
        `processed` of `total` archive entries are done. The server keeps the last 100
        imports in memory: after a restart the id is unknown (404), and an import the restart
        cut short changed nothing.
      security:
        - {}
        - bearerAuth: [read]
      responses:
        '200':
          description: The import's record.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImportRecord'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/changes:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [index]
      operationId: getChanges
      summary: What changed in the project since a revision (incremental sync)
      description: |
        For software that mirrors a project: every entity and every image file created,
        replaced or deleted after revision `since`, each once, with the revision and operation
        of its last change, ascending by revision, a page at a time (follow `next`). Deletions
        are tombstones (`op: deleted`), kept for `--tombstone-days` (90 by default). The answer's
        `revision` is the project's current one: once the last page is read, it is the `since`
        of the next sync (the project's answer and the index's `Idmat-Revision` header carry it
        too). `since` 0 (the default) lists the whole project as it is, plus the tombstones
        still kept: what a mirror starting empty needs. A `since` that cannot be answered
        completely any more, because deletions after it were pruned, or because it lies beyond
        the project's revision (the project was deleted and made again), is 410 R-API-SINCE:
        reload the index, then sync from its revision. To replay: GET each created or replaced
        item's `links.self` (an image's file, or its texture's image listing), drop each deleted
        one (a deleted texture takes its image files with it).
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Since'
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of changes.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ChangePage'
              example:
                project: Demo
                revision: 42
                since: 40
                items:
                  - {revision: 41, kind: material, name: Oak, op: replaced,
                     links: {self: /v1/projects/Demo/materials/Oak}}
                  - {revision: 42, kind: image, name: OakGrain, file: diffuse_std.jpg,
                     op: deleted,
                     links: {self: /v1/projects/Demo/textures/OakGrain/images/diffuse_std.jpg}}
                next: null
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '410':
          $ref: '#/components/responses/SinceGone'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [index]
      operationId: headChanges
      summary: What changed in the project since a revision, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Since'
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
      responses:
        '200':
          description: A page of changes.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '410':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [index]
      operationId: optionsChanges
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/tokens:
    get:
      tags: [tokens]
      operationId: listTokens
      summary: List the bearer tokens
      description: Every token, revoked and expired ones too, without its secret.
      security:
        - bearerAuth: [admin]
      responses:
        '200':
          description: All tokens, on one page.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TokenPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    post:
      tags: [tokens]
      operationId: createToken
      summary: Create a bearer token
      description: |
        Creates a token of a scope, for one project or for all (`project` null or absent). The
        answer carries the secret in `token`: it is shown this once and stored only as its
        SHA-256.
      security:
        - bearerAuth: [admin]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TokenCreate'
            examples:
              upload:
                value: {scope: write, project: acme, name: ACME upload, expires_days: 365}
      responses:
        '201':
          description: The token was created; `token` is its secret.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Location:
              $ref: '#/components/headers/Location'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/NewToken'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [tokens]
      operationId: headListTokens
      summary: List the bearer tokens, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - bearerAuth: [admin]
      responses:
        '200':
          description: All tokens, on one page.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [tokens]
      operationId: optionsListTokens
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/tokens/{id}:
    parameters:
      - $ref: '#/components/parameters/TokenId'
    get:
      tags: [tokens]
      operationId: getToken
      summary: Read a token
      security:
        - bearerAuth: [admin]
      responses:
        '200':
          description: The token, without its secret.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Token'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    delete:
      tags: [tokens]
      operationId: revokeToken
      summary: Revoke a token
      description: The token stops working at once; it stays listed as revoked.
      security:
        - bearerAuth: [admin]
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [tokens]
      operationId: headToken
      summary: Read a token, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - bearerAuth: [admin]
      responses:
        '200':
          description: The token, without its secret.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [tokens]
      operationId: optionsToken
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/materials:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [materials]
      operationId: listMaterials
      summary: List the materials
      description: A page of the project's materials in name order; `q` keeps those whose name contains it, ignoring case.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of materials.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MaterialPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [materials]
      operationId: headListMaterials
      summary: List the materials, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of materials.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [materials]
      operationId: optionsListMaterials
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/materials/{name}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [materials]
      operationId: getMaterial
      summary: Read a material
      description: |
        The material's envelope with its document as stored. With `resolved=true` the
        envelope also carries `resolved`: the document with all its metamaterial's members
        (material parameters and the metamaterial's own) added where the material lacks them,
        the material's own values winning (R-META-1); its ETag then changes with the
        metamaterial too. `warnings` also holds what is found at read time: R-TEX-5 when a map
        parameter names a texture that has no image of that map.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/Resolved'
      responses:
        '200':
          description: The material.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MaterialEntity'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    put:
      tags: [materials]
      operationId: putMaterial
      summary: Create or replace a material
      description: |
        Creates the material (201 with Location) or replaces its document (200); idempotent.
        A replacement keeps the name's stored spelling. A Name in the body is optional and
        must equal the URL's ignoring case. References (its texture maps, Mapping (when a name) and Metamaterial) must name
        entities of the right kind in the same project (422 R-ENT-2); a name that another
        entity of any kind has, ignoring case, is 409 R-NAME-2. An AlphaMap needs Overlay true
        (the effective one: the material's, else its metamaterial's): 422 otherwise. Warnings
        (R-PAR, R-TEX-5): Alpha below 1 or any AlphaMap; Diffuse more than 0.05 in a channel
        from the mean of its DiffuseMap's image; a map naming a texture without an image of
        that map.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
        - $ref: '#/components/parameters/IfNoneMatchStar'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: './material-index.schema.json#/$defs/Material'
      responses:
        '200':
          $ref: '#/components/responses/MaterialStored'
        '201':
          $ref: '#/components/responses/MaterialCreated'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    patch:
      tags: [materials]
      operationId: patchMaterial
      summary: Change a material by a merge patch
      description: |
        Applies a JSON merge patch (RFC 7396) to the stored document and validates the
        result like a PUT. Without If-Match it applies to the revision read; a concurrent
        change in between is answered 412 rather than lost.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        $ref: '#/components/requestBodies/MaterialMergePatch'
      responses:
        '200':
          $ref: '#/components/responses/MaterialStored'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [materials]
      operationId: deleteMaterial
      summary: Delete a material
      description: Deletes the material; 409 with its `referrers` while another entity refers to it (R-ENT-2).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Referenced'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [materials]
      operationId: headMaterial
      summary: Read a material, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/Resolved'
      responses:
        '200':
          description: The material.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [materials]
      operationId: optionsMaterial
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/materials/{name}/resolved:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [materials]
      operationId: getResolvedMaterial
      summary: The effective material, as a renderer needs it
      description: |
        The material on the movement-data level: its metamaterial merged in, the material's own
        values winning (R-META-1); every parameter present, absent ones with their defaults
        (listed in `Defaults`); the taxonomy with its defaults (R-TAX-1); for every map the
        texture, the mapping that applies and where it came from (`MappingSource`: R-MAP-4,
        R-META-2, R-META-3, or `generated` from `Size` or the texture's `PatchSize` with `patch`,
        unless `DoNotRescale`, R-META-4), the images the texture holds of it, and `Url`: the
        versioned URL (`?v=`, cacheable forever) of its image at `res` in `format`. `Overlay`
        is passed through (R-META-5). `Profile` is the material's class (R-PROF); with
        `profile=phong` only what the Phong profile carries is answered. The ETag changes with
        everything the answer depends on (material, metamaterial, textures and their images,
        mappings, derivative settings). Warnings: maps that cannot be rendered (R-ENT-2,
        R-TEX-5), a Phong material with a DiffuseMap and no way to true scale (R-PROF-1).
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/RenderRes'
        - $ref: '#/components/parameters/RenderFormat'
        - $ref: '#/components/parameters/RenderPatch'
        - $ref: '#/components/parameters/RenderProfile'
      responses:
        '200':
          description: The effective material.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ResolvedAnswer'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/materials/{name}/gltf:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [materials]
      operationId: getMaterialGltf
      summary: The material as a glTF 2.0 asset
      description: |
        The effective material (as `/resolved` makes it, with the same `res`, `patch` and
        `profile`) as one glTF 2.0 material on a small UV sphere: pbrMetallicRoughness (base
        colour from Diffuse or the DiffuseMap), normalTexture, KHR_materials_sheen (colour from
        the SheenMap's RGB, roughness from its alpha), the alpha mode from Alpha or the AlphaMap,
        emissive, KHR_texture_transform from the mappings. Image URIs are this server's
        versioned URLs (`?v=`) relative to the asset's own URL (`../../textures/Oak/images/
        diffuse_std.jpg?v=…`, resolved against `.../materials/{name}/`, as every glTF loader
        does): the maps' images, and server-made packed derivatives where glTF wants channels
        together (`metallic_roughness`: roughness in G, metalness in B; `diffuse_alpha`: diffuse
        RGB with the AlphaMap in A), under `.../materials/{name}/images/`. The mesh's buffer is
        a `data:` URI, so a page
        that fetches the asset under a Content-Security-Policy needs `connect-src data:` (the
        catalog's does). Warnings (what glTF cannot carry, rule R-API-GLTF, and
        those of `/resolved`) are in `asset.extras.warnings`. With `embed=glb` the same asset
        as one self-contained binary `.glb`, its images embedded (PNG or JPEG); while an image
        it needs is still being made, 503 with Retry-After (the derivative is queued: try
        again).
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/RenderRes'
        - name: format
          in: query
          description: |
            The format of the maps' images: `jpg` or `png` (core glTF reads no WebP); by
            default each source's own, a WebP source as PNG. Sheen (with alpha) and the packed
            images are always PNG.
          schema:
            type: string
            enum: [jpg, jpeg, png]
        - $ref: '#/components/parameters/RenderPatch'
        - $ref: '#/components/parameters/RenderProfile'
        - name: embed
          in: query
          description: '`glb`: answer one binary .glb with the images embedded.'
          schema:
            type: string
            enum: [glb]
      responses:
        '200':
          description: The asset.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            model/gltf+json:
              schema:
                $ref: '#/components/schemas/Gltf'
            model/gltf-binary:
              schema:
                type: string
                contentMediaType: model/gltf-binary
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '500':
          $ref: '#/components/responses/ServerError'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/materials/{name}/images/{image}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
      - name: image
        in: path
        required: true
        description: |
          `<kind>_<res>.png`: a derivative the server packs from two of the material's maps for
          glTF: `metallic_roughness` (R 255, roughness in G, metalness in B, from the
          RoughnessMap's and MetalnessMap's textures; a map absent is white), `diffuse_alpha`
          (the DiffuseMap's RGB, the AlphaMap in A), `alpha` (white, the AlphaMap in A); res
          low, std or high. Each source is resampled by its meaning to the resolution's edge,
          both to the smaller common size, and the result encoded as PNG.
        schema:
          type: string
          pattern: '^(metallic_roughness|diffuse_alpha|alpha)_(low|std|high)\.png$'
          examples: [metallic_roughness_std.png]
    get:
      tags: [materials]
      operationId: getMaterialPackedImage
      summary: A packed derivative of the material's maps
      description: |
        Served as texture derivatives are: the strong ETag comes from the cache key (the kind,
        both sources' SHA-256, the edge, the encoder and pipeline), so a 304 costs no pixels; a
        miss is computed once by the derivative workers while the request waits. The glTF asset
        points at these with `?v=` (immutable while current; a stale `v` is 404 R-API-VERSION).
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/ImageVersion'
      responses:
        '200':
          $ref: '#/components/responses/ImageFile'
        '304':
          $ref: '#/components/responses/ImageNotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '500':
          $ref: '#/components/responses/ServerError'
        '503':
          $ref: '#/components/responses/DerivativeUnavailable'
  /v1/projects/{project}/metamaterials:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [metamaterials]
      operationId: listMetamaterials
      summary: List the metamaterials
      description: A page of the project's metamaterials in name order; `q` keeps those whose name contains it, ignoring case.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of metamaterials.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MetamaterialPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [metamaterials]
      operationId: headListMetamaterials
      summary: List the metamaterials, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of metamaterials.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [metamaterials]
      operationId: optionsListMetamaterials
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/metamaterials/{name}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [metamaterials]
      operationId: getMetamaterial
      summary: Read a metamaterial
      description: The metamaterial's envelope with its document as stored.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The metamaterial.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MetamaterialEntity'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    put:
      tags: [metamaterials]
      operationId: putMetamaterial
      summary: Create or replace a metamaterial
      description: |
        Creates the metamaterial (201 with Location) or replaces its document (200); idempotent.
        A replacement keeps the name's stored spelling. A Name in the body is optional and
        must equal the URL's ignoring case. Besides its own members a metamaterial may carry
        every material parameter (Diffuse, Specular, Shininess, Emission, Alpha, Ambient, every
        map, Mapping, Size), which its materials inherit where they lack them. References (its texture maps, Mapping, DeltaMapping and SheenMapping) must name
        entities of the right kind in the same project (422 R-ENT-2); a name that another
        entity of any kind has, ignoring case, is 409 R-NAME-2. An AlphaMap needs Overlay true
        wherever it takes effect: a change that leaves a material of this metamaterial with an
        effective AlphaMap but no effective Overlay true is 422, listing the materials.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
        - $ref: '#/components/parameters/IfNoneMatchStar'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: './material-index.schema.json#/$defs/Metamaterial'
      responses:
        '200':
          $ref: '#/components/responses/MetamaterialStored'
        '201':
          $ref: '#/components/responses/MetamaterialCreated'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    patch:
      tags: [metamaterials]
      operationId: patchMetamaterial
      summary: Change a metamaterial by a merge patch
      description: |
        Applies a JSON merge patch (RFC 7396) to the stored document and validates the
        result like a PUT. Without If-Match it applies to the revision read; a concurrent
        change in between is answered 412 rather than lost.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        $ref: '#/components/requestBodies/MetamaterialMergePatch'
      responses:
        '200':
          $ref: '#/components/responses/MetamaterialStored'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [metamaterials]
      operationId: deleteMetamaterial
      summary: Delete a metamaterial
      description: Deletes the metamaterial; 409 with its `referrers` while another entity refers to it (R-ENT-2).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Referenced'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [metamaterials]
      operationId: headMetamaterial
      summary: Read a metamaterial, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The metamaterial.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [metamaterials]
      operationId: optionsMetamaterial
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/mappings:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [mappings]
      operationId: listMappings
      summary: List the mappings
      description: A page of the project's mappings in name order; `q` keeps those whose name contains it, ignoring case.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of mappings.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MappingPage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [mappings]
      operationId: headListMappings
      summary: List the mappings, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of mappings.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [mappings]
      operationId: optionsListMappings
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/mappings/{name}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [mappings]
      operationId: getMapping
      summary: Read a mapping
      description: The mapping's envelope with its document as stored.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The mapping.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MappingEntity'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    put:
      tags: [mappings]
      operationId: putMapping
      summary: Create or replace a mapping
      description: |
        Creates the mapping (201 with Location) or replaces its document (200); idempotent.
        A replacement keeps the name's stored spelling. A Name in the body is optional and
        must equal the URL's ignoring case. References (nothing (a mapping makes no references)) must name
        entities of the right kind in the same project (422 R-ENT-2); a name that another
        entity of any kind has, ignoring case, is 409 R-NAME-2. ScaleS and ScaleT may be
        negative (a mirrored texture); 0 is refused (422 R-MAP-1).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
        - $ref: '#/components/parameters/IfNoneMatchStar'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: './material-index.schema.json#/$defs/Mapping'
      responses:
        '200':
          $ref: '#/components/responses/MappingStored'
        '201':
          $ref: '#/components/responses/MappingCreated'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    patch:
      tags: [mappings]
      operationId: patchMapping
      summary: Change a mapping by a merge patch
      description: |
        Applies a JSON merge patch (RFC 7396) to the stored document and validates the
        result like a PUT. Without If-Match it applies to the revision read; a concurrent
        change in between is answered 412 rather than lost.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        $ref: '#/components/requestBodies/MappingMergePatch'
      responses:
        '200':
          $ref: '#/components/responses/MappingStored'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [mappings]
      operationId: deleteMapping
      summary: Delete a mapping
      description: Deletes the mapping; 409 with its `referrers` while another entity refers to it (R-ENT-2).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Referenced'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [mappings]
      operationId: headMapping
      summary: Read a mapping, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The mapping.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [mappings]
      operationId: optionsMapping
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/textures:
    parameters:
      - $ref: '#/components/parameters/Project'
    get:
      tags: [textures]
      operationId: listTextures
      summary: List the textures
      description: A page of the project's textures in name order; `q` keeps those whose name contains it, ignoring case.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of textures.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TexturePage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [textures]
      operationId: headListTextures
      summary: List the textures, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/Limit'
        - $ref: '#/components/parameters/Cursor'
        - $ref: '#/components/parameters/Q'
      responses:
        '200':
          description: A page of textures.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [textures]
      operationId: optionsListTextures
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/textures/{name}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [textures]
      operationId: getTexture
      summary: Read a texture
      description: The texture's envelope with its document as stored.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The texture.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TextureEntity'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    put:
      tags: [textures]
      operationId: putTexture
      summary: Create or replace a texture
      description: |
        Creates the texture (201 with Location) or replaces its document (200); idempotent.
        A replacement keeps the name's stored spelling. A Name in the body is optional and
        must equal the URL's ignoring case. References (its Mapping (when a name)) must name
        entities of the right kind in the same project (422 R-ENT-2); a name that another
        entity of any kind has, ignoring case, is 409 R-NAME-2.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
        - $ref: '#/components/parameters/IfNoneMatchStar'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: './material-index.schema.json#/$defs/Texture'
      responses:
        '200':
          $ref: '#/components/responses/TextureStored'
        '201':
          $ref: '#/components/responses/TextureCreated'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/NameTaken'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    patch:
      tags: [textures]
      operationId: patchTexture
      summary: Change a texture by a merge patch
      description: |
        Applies a JSON merge patch (RFC 7396) to the stored document and validates the
        result like a PUT. Without If-Match it applies to the revision read; a concurrent
        change in between is answered 412 rather than lost.
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      requestBody:
        $ref: '#/components/requestBodies/TextureMergePatch'
      responses:
        '200':
          $ref: '#/components/responses/TextureStored'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [textures]
      operationId: deleteTexture
      summary: Delete a texture
      description: Deletes the texture; 409 with its `referrers` while another entity refers to it (R-ENT-2).
      security:
        - bearerAuth: [write]
      parameters:
        - $ref: '#/components/parameters/IfMatch'
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Referenced'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [textures]
      operationId: headTexture
      summary: Read a texture, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The texture.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
            ETag:
              $ref: '#/components/headers/ETag'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [textures]
      operationId: optionsTexture
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/textures/{name}/images:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
    get:
      tags: [textures]
      operationId: listTextureImages
      summary: List a texture's image files
      description: Every image uploaded for the texture, with what its checks found.
      security:
        - {}
        - bearerAuth: [read]
      responses:
        '200':
          description: The texture's images, on one page.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImagePage'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
    head:
      tags: [textures]
      operationId: headListTextureImages
      summary: List a texture's image files, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      responses:
        '200':
          description: The texture's images, on one page.
          headers:
            X-Request-Id:
              $ref: '#/components/headers/X-Request-Id'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [textures]
      operationId: optionsListTextureImages
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/projects/{project}/textures/{name}/images/{file}:
    parameters:
      - $ref: '#/components/parameters/Project'
      - $ref: '#/components/parameters/EntityName'
      - $ref: '#/components/parameters/ImageFile'
    get:
      tags: [textures]
      operationId: getTextureImage
      summary: Download an image file, or a derivative of one
      description: |
        An uploaded file is answered as stored (after any colour profile was removed,
        R-TEX-3): the ETag is its SHA-256; `Range` (one range) answers 206, a range outside the
        file 416 (R-API-RANGE).

        Any other `<map>_<res>.<ext>` is answered with a **derivative** made from the
        texture's uploads of that map: target longer edge low 512, std 1024 (or the texture's
        `StdEdge`), high twice std; the source is the upload of exactly that resolution, else
        the smallest upload at least as large, else the largest (never upscaled:
        `X-Image-Width` and `X-Image-Height` give the real size). When an upload of exactly
        that map and resolution exists, every format of it has that upload's width and height
        (another format is a conversion, not a resize). Colour is filtered in linear
        light, normal maps as unit vectors, data maps as plain values. `<map>_<res>` without an
        extension negotiates the format from `Accept` (WebP when accepted, else the source's)
        and answers `Vary: Accept`. The strong ETag derives from everything that makes the
        bytes (source, map, size, format, encoder settings, pipeline version), so
        `If-None-Match` is answered 304 without touching pixels. A derivative not in the cache
        is computed once however many ask for it at the same time (they all wait for the same
        job); when every worker is busy and the queue (`--derive-queue`) is full the answer is
        503 with `Retry-After`, at once, and cache hits keep being served meanwhile. 404 when
        the texture has no image of that map; 422 (R-TEX-1) when the derivative cannot be
        made in that format (a sheen with alpha as JPEG).

        **Caching.** A name-addressed URL answers what is current, which changes when a file
        is uploaded again: `Cache-Control: no-cache` (`private, no-cache` in a private
        project), so caches revalidate, and the strong ETag makes that a cheap 304. The
        **versioned URL** `…/images/diffuse_std.jpg?v=<ETag without its quotes>` (as listings
        and material reads give it: `links.versioned`, `links.maps`) never changes: `public,
        max-age=31536000, immutable` (`private, …` in a private project), and 404
        R-API-VERSION once that version is no longer current.
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - $ref: '#/components/parameters/ImageVersion'
        - name: Range
          in: header
          description: One byte range, `bytes=a-b`, `bytes=a-` or `bytes=-n`.
          schema:
            type: string
            examples: [bytes=0-1023]
      responses:
        '200':
          $ref: '#/components/responses/ImageFile'
        '206':
          $ref: '#/components/responses/ImageFile'
        '304':
          $ref: '#/components/responses/ImageNotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/ImageNotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '416':
          $ref: '#/components/responses/RangeNotSatisfiable'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/DerivativeUnavailable'
    put:
      tags: [textures]
      operationId: putTextureImage
      summary: Upload an image file
      description: |
        The body is the file (`curl -T diffuse_std.jpg …/images/`), at most `--max-upload-bytes`.
        Its format is decided by its content (R-TEX-1: JPEG, PNG or WebP, else 415), its size
        limited before any pixel is decoded (`--max-image-pixels`, `--max-image-edge`: 422
        R-API-IMAGE-SIZE); it is decoded in full, an embedded colour profile handled as
        `--icc` says (R-TEX-3), and checked against the map it is for (grey maps grey, sheen
        RGBA, ...: 422 with every fault, `warnings` for the should-rules such as R-TEX-2).
        201 for a new file, 200 for a replacement. The decoding, checks and storing run on an
        upload worker (`--max-decodes`); an upload that finds the queue full
        (`--upload-queue`), or no worker within `--decode-wait`, or the server shutting down, is
        answered 503 with `Retry-After` and not stored.
      security:
        - bearerAuth: [write]
      parameters:
        - name: If-Match
          in: header
          description: The ETag (SHA-256) of the file being replaced; 412 otherwise.
          schema:
            type: string
        - $ref: '#/components/parameters/IfNoneMatchStar'
        - name: warm
          in: query
          description: |
            `1`: compute this upload's low, std and high derivatives (in its format) right
            after it is stored, without waiting for a GET, as `--warm` does for every upload.
            They are queued (refused silently when the queue is full); the answer does not wait.
          schema:
            type: string
            enum: ['1']
      requestBody:
        required: true
        content:
          image/jpeg:
            schema:
              type: string
              contentMediaType: image/jpeg
          image/png:
            schema:
              type: string
              contentMediaType: image/png
          image/webp:
            schema:
              type: string
              contentMediaType: image/webp
          application/octet-stream:
            schema:
              type: string
              contentMediaType: application/octet-stream
      responses:
        '200':
          $ref: '#/components/responses/ImageStored'
        '201':
          $ref: '#/components/responses/ImageStored'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/ImageInvalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    delete:
      tags: [textures]
      operationId: deleteTextureImage
      summary: Delete an image file
      security:
        - bearerAuth: [write]
      parameters:
        - name: If-Match
          in: header
          description: The ETag (SHA-256) of the file; 412 otherwise.
          schema:
            type: string
      responses:
        '204':
          $ref: '#/components/responses/Deleted'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '403':
          $ref: '#/components/responses/Forbidden'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '412':
          $ref: '#/components/responses/PreconditionFailed'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
        '507':
          $ref: '#/components/responses/InsufficientStorage'
    head:
      tags: [textures]
      operationId: headTextureImage
      summary: Download an image file, or a derivative of one, headers only
      description: 'The GET without its body: the same status and headers.'
      security:
        - {}
        - bearerAuth: [read]
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
        - name: Range
          in: header
          description: One byte range, `bytes=a-b`, `bytes=a-` or `bytes=-n`.
          schema:
            type: string
            examples: [bytes=0-1023]
      responses:
        '200':
          $ref: '#/components/responses/ImageFileHead'
        '206':
          $ref: '#/components/responses/ImageFileHead'
        '304':
          $ref: '#/components/responses/ImageNotModified'
        '400':
          $ref: '#/components/responses/HeadProblem'
        '401':
          $ref: '#/components/responses/HeadProblem'
        '403':
          $ref: '#/components/responses/HeadProblem'
        '404':
          $ref: '#/components/responses/HeadProblem'
        '405':
          $ref: '#/components/responses/HeadProblem'
        '413':
          $ref: '#/components/responses/HeadProblem'
        '414':
          $ref: '#/components/responses/HeadProblem'
        '431':
          $ref: '#/components/responses/HeadProblem'
        '416':
          $ref: '#/components/responses/HeadProblem'
        '422':
          $ref: '#/components/responses/HeadProblem'
        '503':
          $ref: '#/components/responses/HeadProblem'
    options:
      tags: [textures]
      operationId: optionsTextureImage
      summary: The methods the resource allows
      description: |
        204 with `Allow`; with `--cors-origin`, a CORS preflight from an allowed origin is
        answered here too (`Access-Control-Allow-Methods`, `-Headers`, `-Max-Age`).
      security: []
      responses:
        '204':
          $ref: '#/components/responses/Options'
        '400':
          $ref: '#/components/responses/BadRequest'
        '413':
          $ref: '#/components/responses/TooLarge'
        '414':
          $ref: '#/components/responses/TargetTooLong'
        '431':
          $ref: '#/components/responses/HeaderTooLarge'
        '503':
          $ref: '#/components/responses/Unavailable'
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      bearerFormat: idmat_…
      description: |
        A token of scope read, write or admin, bound to one project or to all, or of scope
        metrics (bound to none: it reads GET /metrics only). The roles an operation lists are
        the scopes it takes; write includes read, admin includes both.
  parameters:
    Project:
      name: project
      in: path
      required: true
      description: |
        The project's name, case-tolerant. A string that is not a valid name is 404 R-NAME-1
        (longer than 128 characters: R-API-NAME-LENGTH).
      schema:
        $ref: './material-index.schema.json#/$defs/Name'
    EntityName:
      name: name
      in: path
      required: true
      description: |
        The entity's name, case-tolerant. A string that is not a valid name is 404 R-NAME-1 to
        GET, HEAD and DELETE, and 422 R-NAME-1 to PUT (longer than 128 characters:
        R-API-NAME-LENGTH).
      schema:
        $ref: './material-index.schema.json#/$defs/Name'
    ImageFile:
      name: file
      in: path
      required: true
      description: |
        The spec's file name `<map>_<res>.<ext>` (R-TEX-5), `<map>` one of diffuse,
        diffuse_delta, metalness, normals, roughness, roughness_delta, sheen, alpha, `<res>`
        low, std or high, `<ext>` png, jpg, jpeg or webp; in any case: a file is stored under
        its canonical name (lower case, `.jpg` for JPEG; an upload under another spelling gets
        an R-TEX-5 warning) and every spelling finds it. A PUT to another name is 422
        R-NAME-1; GET and DELETE of one 404. GET also takes `<map>_<res>` without an extension
        (the format is negotiated from `Accept`); PUT and DELETE need the extension.
      schema:
        type: string
        pattern: '^[A-Za-z_]+_[A-Za-z]+(\.[A-Za-z]+)?$'
        examples: [diffuse_std.jpg, diffuse_std]
    ImageVersion:
      name: v
      in: query
      description: |
        The version of the image asked for: its strong ETag without the quotes (a stored
        file's SHA-256, a derivative's `d…`), as `links.versioned` and `links.maps` give it.
        When current the answer is `Cache-Control: public, max-age=31536000, immutable`;
        otherwise 404 R-API-VERSION.
      schema:
        type: string
        examples: [d0123456789abcdef0123456789abcdef01234567]
    TokenId:
      name: id
      in: path
      required: true
      description: The token's id.
      schema:
        type: integer
        minimum: 1
    SearchQ:
      name: q
      in: query
      description: |
        Words (1 to 8, at most 256 characters; letters, digits and non-ASCII letters, separated
        by spaces, `_`, `-`, `.`, `,` or `/`), each of which must be a word of the material's
        name (split at `_`, `-`, camelCase and between letters and digits: `OakNatural_03` has
        the words oaknatural, oak, natural, 03) or of its project's name or title, ignoring
        case; a word ending in `*` matches as a prefix (`q=oak nat*`; prefixes of 2 or 3
        characters are indexed, longer ones cost more). Only filters: the order stays.
      schema:
        type: string
        maxLength: 256
    SearchClass:
      name: class
      in: query
      description: The material class its taxonomy's `mat` decides (R-TAX).
      schema:
        type: string
        enum: [wood, metal, plastic, mineral, cover, transparent, other]
    SearchMat:
      name: mat
      in: query
      description: The taxonomy's `mat` code (R-TAX), e.g. `oak`, `iron`, `leath`.
      schema:
        type: string
        enum: [oak, beech, spruc, pine, maple, chry, teak, alu, hqust, iron, coppr, brass, gold,
               silvr, chro, pvc, polye, ceram, marbl, concr, leath, fabri, velv, glass, paper]
    SearchCoa:
      name: coa
      in: query
      description: The taxonomy's `coa` code (R-TAX).
      schema:
        type: string
        enum: [nc, wa, sh, fi, oi, pu, ep, el, an, pc]
    SearchProfile:
      name: profile
      in: query
      description: The material's profile (R-PROF); `pbr` when it or its metamaterial has a map other than DiffuseMap.
      schema:
        type: string
        enum: [phong, pbr]
    SearchHasMap:
      name: has_map
      in: query
      description: Map names separated by commas; keeps materials that have every one (as their own or their metamaterial's map parameter).
      schema:
        type: string
        pattern: '^(diffuse|roughness|metalness|normals|sheen|alpha|diffuse_delta|roughness_delta)(,(diffuse|roughness|metalness|normals|sheen|alpha|diffuse_delta|roughness_delta))*$'
    SearchProject:
      name: project
      in: query
      description: Only this project's materials (case-tolerant); a project the caller may not read has none.
      schema:
        $ref: './material-index.schema.json#/$defs/Name'
    TaxRouMin:
      name: rou_min
      in: query
      description: Keeps materials whose effective `rou` (roughness, the class default when not given) is at least this; materials whose class has no `rou` never match.
      schema:
        type: number
    TaxRouMax:
      name: rou_max
      in: query
      description: Keeps materials whose effective `rou` (roughness, the class default when not given) is at most this; materials whose class has no `rou` never match.
      schema:
        type: number
    TaxBriMin:
      name: bri_min
      in: query
      description: Keeps materials whose effective `bri` (brightness, the class default when not given) is at least this; materials whose class has no `bri` never match.
      schema:
        type: number
    TaxBriMax:
      name: bri_max
      in: query
      description: Keeps materials whose effective `bri` (brightness, the class default when not given) is at most this; materials whose class has no `bri` never match.
      schema:
        type: number
    TaxConMin:
      name: con_min
      in: query
      description: Keeps materials whose effective `con` (contrast, the class default when not given) is at least this; materials whose class has no `con` never match.
      schema:
        type: number
    TaxConMax:
      name: con_max
      in: query
      description: Keeps materials whose effective `con` (contrast, the class default when not given) is at most this; materials whose class has no `con` never match.
      schema:
        type: number
    TaxFreMin:
      name: fre_min
      in: query
      description: Keeps materials whose effective `fre` (fresnel, the class default when not given) is at least this; materials whose class has no `fre` never match.
      schema:
        type: number
    TaxFreMax:
      name: fre_max
      in: query
      description: Keeps materials whose effective `fre` (fresnel, the class default when not given) is at most this; materials whose class has no `fre` never match.
      schema:
        type: number
    TaxRefMin:
      name: ref_min
      in: query
      description: Keeps materials whose effective `ref` (refraction, the class default when not given) is at least this; materials whose class has no `ref` never match.
      schema:
        type: number
    TaxRefMax:
      name: ref_max
      in: query
      description: Keeps materials whose effective `ref` (refraction, the class default when not given) is at most this; materials whose class has no `ref` never match.
      schema:
        type: number
    Since:
      name: since
      in: query
      description: |
        The project revision the client has seen (0: none, list everything); 400 R-API-QUERY
        unless a whole number of 0 or more, 410 R-API-SINCE when it can no longer be answered.
      schema:
        type: integer
        minimum: 0
        default: 0
    Limit:
      name: limit
      in: query
      description: Items per page (400 R-API-QUERY outside 1..1000).
      schema:
        type: integer
        minimum: 1
        maximum: 1000
        default: 100
    Cursor:
      name: cursor
      in: query
      description: Where to continue; take it from the `next` link of the previous page.
      schema:
        type: string
        pattern: '^[A-Za-z0-9_-]+$'
    Q:
      name: q
      in: query
      description: Keeps the entities whose name contains q, ignoring case.
      schema:
        $ref: './material-index.schema.json#/$defs/Name'
    Resolved:
      name: resolved
      in: query
      description: |
        `true` or `1` adds `resolved`: the material with its metamaterial merged in; anything
        else (`false`, `0`, absent) leaves it out.
      schema:
        type: string
        enum: ['true', 'false', '1', '0']
        default: 'false'
    RenderRes:
      name: res
      in: query
      description: The resolution of the image URLs answered (R-TEX-6).
      schema:
        type: string
        enum: [low, std, high]
        default: std
    RenderFormat:
      name: format
      in: query
      description: The format of the image URLs answered; by default each source's own.
      schema:
        type: string
        enum: [jpg, jpeg, png, webp]
    RenderPatch:
      name: patch
      in: query
      description: |
        `W,H`: the geometry's patch size in metres, two decimals above 0 and at most 1000000.
        Where no Mapping applies, a mapping is generated from the material's Size, else the
        texture's PatchSize (ScaleS = Width / W, ScaleT = Height / H), unless DoNotRescale is
        true (R-META-4, R-SIZE-1, R-TEX-7).
      schema:
        type: string
        pattern: '^[0-9.eE+-]+,[0-9.eE+-]+$'
        examples: ['0.5,0.5']
    RenderProfile:
      name: profile
      in: query
      description: |
        `phong`: only what the Phong profile carries (R-PROF-1: the scalar parameters and the
        DiffuseMap); `pbr` (default): everything (R-PROF-2).
      schema:
        type: string
        enum: [phong, pbr]
        default: pbr
    IfMatch:
      name: If-Match
      in: header
      description: |
        Write only if the resource is still at this version: one or more ETags from an
        earlier answer, or `*` (it must exist). Otherwise 412 R-API-PRECONDITION.
      schema:
        type: string
        examples: ['"1.42"']
    IfNoneMatch:
      name: If-None-Match
      in: header
      description: The ETags the client has; 304 when one is current.
      schema:
        type: string
        examples: ['"1.42"']
    IfNoneMatchStar:
      name: If-None-Match
      in: header
      description: '`*`: create only; 412 R-API-PRECONDITION when the entity exists.'
      schema:
        type: string
        const: '*'
  headers:
    Idmat-Revision:
      description: |
        The project revision the answer belongs to (the ETag is opaque): the `since` of a
        mirror's next GET .../changes.
      schema:
        type: integer
        minimum: 1
    X-Request-Id:
      description: The id of this request, as in the access log; on every response.
      required: true
      schema:
        type: string
        pattern: '^[A-Za-z0-9._-]{1,64}$'
    ETag:
      description: |
        The strong entity tag of the version answered: opaque (it reveals no project id and
        no revision, and only this server can read it); send it in If-Match to write
        conditionally, in If-None-Match to read conditionally.
      required: true
      schema:
        type: string
        examples: ['"1.42"']
    Location:
      description: The path of the resource created, in its stored spelling.
      schema:
        type: string
        examples: [/v1/projects/Demo/materials/Oak]
    Content-Range:
      description: The range sent, `bytes a-b/size`; on 416 `bytes */size`.
      schema:
        type: string
        examples: [bytes 0-1023/48213]
    Retry-After:
      description: Seconds after which to try again.
      schema:
        type: integer
        minimum: 1
    X-Image-Width:
      description: |
        The width in pixels of the image sent. On a derivative it is the real size, which is
        smaller than the resolution's target when no upload was large enough (never upscaled);
        not sent with a stored file (its size is in the image list).
      schema:
        type: integer
        minimum: 1
        examples: [1024]
    X-Image-Height:
      description: The height in pixels of the image sent; see X-Image-Width.
      schema:
        type: integer
        minimum: 1
        examples: [512]
    Vary:
      description: |
        `Accept` when the format was negotiated (`<map>_<res>` without an extension): caches
        keep one copy per Accept. (With `--cors-origin`, `Origin` is listed too.)
      schema:
        type: string
        examples: [Accept]
    ImageCacheControl:
      description: |
        Of an image file or derivative: `no-cache` for a name-addressed URL (it changes on
        re-upload; revalidate with the ETag), `public, max-age=31536000, immutable` for a
        versioned URL (`?v=`, current); in a private project `private, no-cache` and
        `private, max-age=31536000, immutable`.
      schema:
        type: string
        enum: [no-cache, 'private, no-cache', 'public, max-age=31536000, immutable',
               'private, max-age=31536000, immutable']
    Cache-Control:
      description: |
        How long the answer may be kept: images see ImageCacheControl;
        `/openapi.yaml` and `/material-index.schema.json` `public, max-age=300`; `/healthz`,
        `/metrics` and the token routes that list or create tokens `no-store`. Refusals and
        503 answers carry none.
      schema:
        type: string
        examples: ['public, max-age=86400']
    Allow:
      description: The methods the resource allows.
      required: true
      schema:
        type: string
        examples: ['GET, HEAD, PUT, PATCH, DELETE, OPTIONS']
    WWW-Authenticate:
      description: A Bearer challenge (RFC 6750); on every 401, and on the 400 of a token in the query.
      schema:
        type: string
        examples: ['Bearer realm="idmatd", error="invalid_token"']
    Challenge:
      description: The Bearer challenge (RFC 6750) of a 401, always sent.
      required: true
      schema:
        type: string
        examples: ['Bearer realm="idmatd", error="invalid_token"']
    Accept-Ranges:
      description: '`bytes` on a stored file: it can be fetched in ranges.'
      schema:
        type: string
        enum: [bytes, none]
  requestBodies:
    MaterialMergePatch:
      required: true
      description: |
        A JSON merge patch (RFC 7396) of the material's document: members given replace (objects
        merge member by member), `null` removes a member. The result must be a valid Material
        document; a Name in it must equal the entity's, ignoring case.
      content:
        application/merge-patch+json:
          schema:
            $ref: '#/components/schemas/MergePatch'
          examples:
            patch:
              summary: sets Shininess, removes Specular
              value: {Shininess: 16, Specular: null}
        application/json:
          schema:
            $ref: '#/components/schemas/MergePatch'
    MetamaterialMergePatch:
      required: true
      description: |
        A JSON merge patch (RFC 7396) of the metamaterial's document: members given replace (objects
        merge member by member), `null` removes a member. The result must be a valid Metamaterial
        document; a Name in it must equal the entity's, ignoring case.
      content:
        application/merge-patch+json:
          schema:
            $ref: '#/components/schemas/MergePatch'
          examples:
            patch:
              summary: sets DoNotRescale, removes SheenMapping
              value: {DoNotRescale: true, SheenMapping: null}
        application/json:
          schema:
            $ref: '#/components/schemas/MergePatch'
    MappingMergePatch:
      required: true
      description: |
        A JSON merge patch (RFC 7396) of the mapping's document: members given replace (objects
        merge member by member), `null` removes a member. The result must be a valid Mapping
        document; a Name in it must equal the entity's, ignoring case.
      content:
        application/merge-patch+json:
          schema:
            $ref: '#/components/schemas/MergePatch'
          examples:
            patch:
              summary: sets ScaleS, removes Rotation
              value: {ScaleS: 2, Rotation: null}
        application/json:
          schema:
            $ref: '#/components/schemas/MergePatch'
    TextureMergePatch:
      required: true
      description: |
        A JSON merge patch (RFC 7396) of the texture's document: members given replace (objects
        merge member by member), `null` removes a member. The result must be a valid Texture
        document; a Name in it must equal the entity's, ignoring case.
      content:
        application/merge-patch+json:
          schema:
            $ref: '#/components/schemas/MergePatch'
          examples:
            patch:
              summary: sets StdEdge and PatchSize
              value: {StdEdge: 2048, PatchSize: {Width: 0.64, Height: 0.64}}
        application/json:
          schema:
            $ref: '#/components/schemas/MergePatch'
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
      description: One fault; exactly one of pointer, header, query, path, method says where (an archive's fault also names its `entry`, with a `pointer` into the index JSON where there is one).
      properties:
        entry:
          type: string
          description: The archive entry at fault ("" for the archive as a whole).
        rule:
          type: string
          examples: [R-PAR-1, R-API-BODY-SIZE]
        message:
          type: string
        pointer:
          type: string
          description: RFC 6901 JSON pointer into the request body ("" = the whole body).
          examples: [/Materials/12/DiffuseMap]
        header:
          type: string
        query:
          type: string
        path:
          type: string
        method:
          type: string
    Issue:
      type: object
      description: A finding about a document, a should-rule it breaks (a warning) or a must-rule (an error).
      required: [pointer, rule, message]
      properties:
        pointer:
          type: string
          description: RFC 6901 JSON pointer into the document.
          examples: [/Ambient]
        rule:
          type: string
          examples: [R-PAR-1]
        message:
          type: string
    ValidationProblem:
      description: A 422 problem; `errors` lists every must-rule broken, `warnings` the should-rules.
      allOf:
        - $ref: '#/components/schemas/Problem'
        - type: object
          properties:
            warnings:
              type: array
              items:
                $ref: '#/components/schemas/Issue'
    ImageProblem:
      description: A 422 problem of an image; `errors` and `warnings` say where by `path`.
      allOf:
        - $ref: '#/components/schemas/Problem'
        - type: object
          properties:
            warnings:
              type: array
              items:
                $ref: '#/components/schemas/ProblemError'
    ReferencedProblem:
      description: A 409 problem of a delete refused because other entities refer to the entity.
      allOf:
        - $ref: '#/components/schemas/Problem'
        - type: object
          properties:
            referrers:
              type: array
              description: Up to 16 of the entities that refer to it.
              items:
                $ref: '#/components/schemas/Referrer'
    Referrer:
      type: object
      required: [kind, name, role, href]
      properties:
        kind:
          $ref: '#/components/schemas/Kind'
        name:
          $ref: './material-index.schema.json#/$defs/Name'
        role:
          type: string
          description: The member that refers.
          examples: [DiffuseMap]
        href:
          type: string
          examples: [/v1/projects/Demo/materials/Oak]
    Kind:
      type: string
      enum: [material, metamaterial, mapping, texture]
    Time:
      type: string
      format: date-time
      description: RFC 3339, UTC, whole seconds.
      examples: ['2026-12-12T06:30:00Z']
    Counts:
      type: object
      description: Entities per kind.
      required: [materials, metamaterials, mappings, textures]
      properties:
        materials:
          type: integer
          minimum: 0
        metamaterials:
          type: integer
          minimum: 0
        mappings:
          type: integer
          minimum: 0
        textures:
          type: integer
          minimum: 0
    Visibility:
      type: string
      enum: [public, private]
      description: public projects can be read anonymously; private ones need a read token.
    ProjectCreate:
      type: object
      description: A new project; only Name is needed (Title defaults to "", Visibility to public).
      required: [Name]
      additionalProperties: false
      properties:
        Name:
          $ref: './material-index.schema.json#/$defs/Name'
        Title:
          type: string
          maxLength: 512
          description: Optional; the project's Title is "" when it is absent.
        Visibility:
          $ref: '#/components/schemas/Visibility'
    ProjectPatch:
      type: object
      additionalProperties: false
      properties:
        Title:
          type: [string, 'null']
          maxLength: 512
        Visibility:
          oneOf:
            - $ref: '#/components/schemas/Visibility'
            - type: 'null'
    Project:
      type: object
      required: [Name, Title, Visibility, revision, created_at, updated_at, links]
      description: A project; members in the spec's style are the client's, lower-case ones the server's.
      properties:
        Name:
          $ref: './material-index.schema.json#/$defs/Name'
        Title:
          type: string
        Visibility:
          $ref: '#/components/schemas/Visibility'
        revision:
          type: integer
          minimum: 1
          description: Grows with every change in the project.
        created_at:
          $ref: '#/components/schemas/Time'
        updated_at:
          $ref: '#/components/schemas/Time'
        counts:
          $ref: '#/components/schemas/Counts'
        links:
          type: object
          required: [self, index, changes, materials, metamaterials, mappings, textures]
          properties:
            self:
              type: string
            index:
              type: string
            changes:
              type: string
            materials:
              type: string
            metamaterials:
              type: string
            mappings:
              type: string
            textures:
              type: string
          additionalProperties:
            type: string
    Next:
      type: [string, 'null']
      description: The next page's path with its cursor; null on the last page.
      examples: ['/v1/projects/Demo/materials?limit=100&cursor=T2Fr']
    SearchHit:
      type: object
      required: [project, name, revision, profile, maps, links]
      properties:
        project:
          $ref: './material-index.schema.json#/$defs/Name'
        name:
          $ref: './material-index.schema.json#/$defs/Name'
        revision:
          type: integer
          minimum: 1
        profile:
          type: string
          enum: [phong, pbr]
        class:
          type: string
          description: The class its effective taxonomy's `mat` decides; absent without a taxonomy.
        taxonomy:
          type: object
          description: The effective taxonomy, with the class's defaults (not `col`).
          required: [mat]
          properties:
            mat: {type: string}
            coa: {type: string}
            rou: {type: number}
            bri: {type: number}
            con: {type: number}
            fre: {type: number}
            ref: {type: number}
          additionalProperties: false
        maps:
          type: array
          description: The maps it has (its own or its metamaterial's map parameters).
          items:
            type: string
            enum: [diffuse, roughness, metalness, normals, sheen, alpha, diffuse_delta,
                   roughness_delta]
        links:
          type: object
          required: [self]
          properties:
            self:
              type: string
            thumbnail:
              type: string
              description: |
                The low-resolution diffuse image of its DiffuseMap texture, negotiated by
                Accept (`…/textures/<T>/images/diffuse_low`); absent without a DiffuseMap.
      additionalProperties: false
    SearchPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/SearchHit'
        next:
          $ref: '#/components/schemas/Next'
      additionalProperties: false
    Change:
      type: object
      required: [revision, kind, name, op, links]
      description: The last change of one entity or image file.
      properties:
        revision:
          type: integer
          minimum: 1
        kind:
          type: string
          enum: [material, metamaterial, mapping, texture, image]
        name:
          description: The entity's name; for an image, its texture's.
          $ref: './material-index.schema.json#/$defs/Name'
        file:
          type: string
          description: An image's file name (kind image only).
        op:
          type: string
          enum: [created, replaced, deleted]
        links:
          type: object
          required: [self]
          properties:
            self:
              type: string
              description: Where it is (or was, for a tombstone).
      additionalProperties: false
    ChangePage:
      type: object
      required: [project, revision, since, items, next]
      properties:
        project:
          $ref: './material-index.schema.json#/$defs/Name'
        revision:
          type: integer
          minimum: 1
          description: The project's current revision.
        since:
          type: integer
          minimum: 0
        items:
          type: array
          items:
            $ref: '#/components/schemas/Change'
        next:
          $ref: '#/components/schemas/Next'
      additionalProperties: false
    ProjectPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/Project'
        next:
          $ref: '#/components/schemas/Next'
    MergePatch:
      type: object
      description: |
        A JSON merge patch (RFC 7396): members of the kind's document, objects merged member by
        member, `null` removing one. Open: the result is validated as a document of the kind.
      additionalProperties: true
    Entity:
      type: object
      description: |
        The envelope of an entity: the server's members and the document as stored (`Name`
        first, in the stored spelling), so that a GET's `document` can be PUT back unchanged.
      required: [kind, name, revision, created_at, updated_at, document, warnings, links]
      properties:
        kind:
          $ref: '#/components/schemas/Kind'
        name:
          $ref: './material-index.schema.json#/$defs/Name'
        revision:
          type: integer
          minimum: 1
          description: The project's revision of the entity's last change.
        created_at:
          $ref: '#/components/schemas/Time'
        updated_at:
          $ref: '#/components/schemas/Time'
        document:
          type: object
          description: The document as stored; its schema is the kind's (see MaterialEntity, ...).
          additionalProperties: true
        warnings:
          type: array
          description: |
            The should-rules the document breaks: those found at its last write, and on a
            material or metamaterial those found at read time (R-TEX-5: a map parameter naming
            a texture without an image of that map).
          items:
            $ref: '#/components/schemas/Issue'
        links:
          type: object
          required: [self]
          properties:
            self:
              type: string
            maps:
              type: object
              description: |
                Materials and metamaterials (of `resolved` with `?resolved=true`): for each map
                parameter whose texture has an image of that map, the versioned URL of the
                map's std image as a GET answers it: the std upload itself
                (`diffuse_std.jpg?v=<sha256>`), else the std derivative in the source's
                format (`normals_std.png?v=d…`). Absent when no map has an image.
              additionalProperties:
                type: string
              examples:
                - DiffuseMap: '/v1/projects/acme/textures/Oak/images/diffuse_std.jpg?v=9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08'
    Scope:
      type: string
      enum: [read, write, admin, metrics]
      description: read; write (includes read); admin (everything, projects and tokens too); metrics (GET /metrics and nothing else; bound to no project, 422 at /project otherwise).
    TokenCreate:
      type: object
      required: [scope]
      additionalProperties: false
      properties:
        scope:
          $ref: '#/components/schemas/Scope'
        project:
          description: The project the token is bound to (422 when there is none of that name); null or absent for all.
          oneOf:
            - $ref: './material-index.schema.json#/$defs/Name'
            - type: 'null'
        name:
          type: string
          maxLength: 128
          description: A label for people.
        expires_days:
          type: integer
          minimum: 1
          maximum: 36500
          description: Days until the token expires; absent for never.
    Token:
      type: object
      required: [id, name, scope, project, created_at, expires_at, revoked, links]
      properties:
        id:
          type: integer
          minimum: 1
        name:
          type: string
        scope:
          $ref: '#/components/schemas/Scope'
        project:
          type: [string, 'null']
          description: The project it is bound to; null for all.
        created_at:
          $ref: '#/components/schemas/Time'
        expires_at:
          oneOf:
            - $ref: '#/components/schemas/Time'
            - type: 'null'
        revoked:
          type: boolean
        links:
          type: object
          required: [self]
          properties:
            self:
              type: string
    NewToken:
      allOf:
        - $ref: '#/components/schemas/Token'
        - type: object
          required: [token]
          properties:
            token:
              type: string
              description: The secret, shown only in this answer.
              examples: [idmat_3q2-7wX…]
    TokenPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/Token'
        next:
          $ref: '#/components/schemas/Next'
    Image:
      type: object
      required: [file, map, res, format, width, height, channels, bytes, sha256, links]
      properties:
        file:
          type: string
          examples: [diffuse_std.jpg]
        map:
          type: string
          enum: [diffuse, diffuse_delta, metalness, normals, roughness, roughness_delta, sheen, alpha]
        res:
          type: string
          enum: [low, std, high]
        format:
          type: string
          enum: [jpeg, png, webp]
        width:
          type: integer
          minimum: 1
        height:
          type: integer
          minimum: 1
        channels:
          type: integer
          minimum: 1
          maximum: 4
        bytes:
          type: integer
          minimum: 1
        sha256:
          type: string
          pattern: '^[0-9a-f]{64}$'
        mean:
          type: object
          description: The mean of each channel in [0, 1] (Red, Green, Blue or Grey; Alpha).
          additionalProperties:
            type: number
        warnings:
          type: array
          description: The should-rules the image breaks, and what was done to a colour profile.
          items:
            $ref: '#/components/schemas/ProblemError'
        icc:
          type: string
          enum: [none, stripped, stripped-non-srgb, stripped-unusable, converted, rejected]
          description: What was done to an embedded colour profile (R-TEX-3).
        links:
          type: object
          required: [self, versioned]
          properties:
            self:
              type: string
            versioned:
              type: string
              description: |
                This very file for good: `self?v=<sha256>`, cacheable for a year
                (`immutable`), 404 R-API-VERSION once the file is replaced.
              examples: ['/v1/projects/acme/textures/Oak/images/diffuse_std.jpg?v=9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08']
    ImagePage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/Image'
        next:
          $ref: '#/components/schemas/Next'
    DatasetCounts:
      type: object
      required: [created, replaced, unchanged, deleted]
      properties:
        created: {type: integer, minimum: 0}
        replaced: {type: integer, minimum: 0}
        unchanged: {type: integer, minimum: 0, description: 'Same document (entities) or the same SHA-256 (images): not rewritten, revision kept.'}
        deleted: {type: integer, minimum: 0, description: Replace mode only.}
    DatasetWarning:
      type: object
      required: [entry, rule, message]
      properties:
        entry:
          type: string
          description: The archive entry (the index JSON, or an image file).
        entity:
          type: string
          description: The entity the warning is about.
        pointer:
          type: string
          description: RFC 6901 pointer into the index JSON (or the OpenConfiguration source).
        rule:
          type: string
        message:
          type: string
    DatasetReport:
      type: object
      required: [project, mode, form, revision, changed, entities, images, entries, warnings, seconds]
      properties:
        project:
          $ref: './material-index.schema.json#/$defs/Name'
        mode:
          type: string
          enum: [replace, merge]
        form:
          type: string
          enum: [index, openconfiguration]
          description: What the archive's JSON was; an OpenConfiguration document was converted.
        revision:
          type: integer
          minimum: 1
        changed:
          type: boolean
          description: False when the data set was already the project's (nothing was written).
        entities:
          $ref: '#/components/schemas/DatasetCounts'
        images:
          $ref: '#/components/schemas/DatasetCounts'
        entries:
          type: integer
          minimum: 0
          description: Files in the archive.
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/DatasetWarning'
        seconds:
          type: number
          minimum: 0
          description: Time the import took.
    ImportRecord:
      type: object
      required: [id, project, mode, state, processed, total, links]
      properties:
        id:
          type: string
        project:
          $ref: './material-index.schema.json#/$defs/Name'
        mode:
          type: string
          enum: [replace, merge]
        state:
          type: string
          enum: [queued, running, done, failed]
        processed:
          type: integer
          minimum: 0
        total:
          type: integer
          minimum: 0
          description: Archive entries; 0 until the archive's headers were read.
        report:
          $ref: '#/components/schemas/DatasetReport'
        problem:
          type: object
          description: 'state failed: the status, detail and errors a synchronous import would have answered.'
          properties:
            status: {type: integer}
            detail: {type: string}
            rule: {type: string}
            errors:
              type: array
              items:
                $ref: '#/components/schemas/ProblemError'
        links:
          type: object
          required: [self]
          properties:
            self: {type: string}
    IndexResult:
      type: object
      required: [project, revision, counts, warnings]
      properties:
        project:
          $ref: './material-index.schema.json#/$defs/Name'
        revision:
          type: integer
          minimum: 1
          description: The project's revision now (also the ETag of GET …/index).
        counts:
          $ref: '#/components/schemas/Counts'
        warnings:
          type: array
          description: The should-rules broken, with pointers into the index.
          items:
            $ref: '#/components/schemas/Issue'
    Profile:
      type: string
      enum: [phong, pbr]
      description: |
        The material's profile (R-PROF): `phong` when it (with its metamaterial) has no map but
        a DiffuseMap, else `pbr`.
    ResolvedAnswer:
      type: object
      required: [name, resolved, warnings, links]
      properties:
        name:
          $ref: './material-index.schema.json#/$defs/Name'
        resolved:
          $ref: '#/components/schemas/EffectiveMaterial'
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Issue'
        links:
          type: object
          required: [self, material]
          properties:
            self:
              type: string
            material:
              type: string
    EffectiveMaterial:
      type: object
      description: |
        Every parameter with its effective value (R-PAR defaults for absent ones: Alpha 1,
        Emission and Specular black, Shininess 1, Diffuse the DiffuseMap image's mean or 0.8
        grey, Ambient from Diffuse), and one entry per map that can be rendered.
      required: [Profile, Ambient, Diffuse, Specular, Shininess, Emission, Alpha, Overlay,
                 DoNotRescale, Defaults]
      properties:
        Name:
          $ref: './material-index.schema.json#/$defs/Name'
        Profile:
          $ref: '#/components/schemas/Profile'
        Ambient:
          type: number
        Diffuse:
          $ref: '#/components/schemas/EffectiveColour'
        Specular:
          $ref: '#/components/schemas/EffectiveColour'
        Shininess:
          type: number
        Emission:
          $ref: '#/components/schemas/EffectiveColour'
        Alpha:
          type: number
        Overlay:
          type: boolean
        DoNotRescale:
          type: boolean
        Size:
          type: object
          properties:
            Width:
              type: number
            Height:
              type: number
        Taxonomy:
          type: object
          additionalProperties: true
        Defaults:
          type: array
          items:
            type: string
        DiffuseMap:
          $ref: '#/components/schemas/EffectiveMap'
        RoughnessMap:
          $ref: '#/components/schemas/EffectiveMap'
        MetalnessMap:
          $ref: '#/components/schemas/EffectiveMap'
        NormalMap:
          $ref: '#/components/schemas/EffectiveMap'
        SheenMap:
          $ref: '#/components/schemas/EffectiveMap'
        AlphaMap:
          $ref: '#/components/schemas/EffectiveMap'
        DiffuseDeltaMap:
          $ref: '#/components/schemas/EffectiveMap'
        RoughnessDeltaMap:
          $ref: '#/components/schemas/EffectiveMap'
      additionalProperties: false
    EffectiveColour:
      type: object
      required: [Red, Green, Blue]
      properties:
        Red:
          type: number
        Green:
          type: number
        Blue:
          type: number
    EffectiveMap:
      type: object
      required: [Texture, Map, Mapping, MappingSource, Images]
      properties:
        Texture:
          $ref: './material-index.schema.json#/$defs/Name'
        Map:
          type: string
          examples: [diffuse]
        Mapping:
          type: object
          required: [TranslationS, TranslationT, Rotation, ScaleS, ScaleT]
          properties:
            TranslationS:
              type: number
            TranslationT:
              type: number
            Rotation:
              type: number
            ScaleS:
              type: number
            ScaleT:
              type: number
        MappingSource:
          type: string
          enum: [texture, material, DeltaMapping, SheenMapping, generated, default]
        MappingName:
          type: string
        GeneratedFrom:
          type: string
          enum: [Size, PatchSize]
        Images:
          type: array
          items:
            type: object
            required: [Res, Width, Height]
            properties:
              Res:
                type: string
                enum: [low, std, high]
              Width:
                type: integer
              Height:
                type: integer
        Url:
          type: string
          description: The versioned URL of the map's image at `res` in `format` (`?v=`, immutable).
          examples: ['/v1/projects/acme/textures/Oak/images/diffuse_std.jpg?v=9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08']
    Gltf:
      type: object
      description: A glTF 2.0 asset (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html).
      required: [asset]
      properties:
        asset:
          type: object
          required: [version]
          properties:
            version:
              const: '2.0'
      additionalProperties: true
    MaterialEntity:
      allOf:
        - $ref: '#/components/schemas/Entity'
        - type: object
          required: [profile]
          properties:
            kind:
              const: material
            profile:
              $ref: '#/components/schemas/Profile'
            document:
              $ref: './material-index.schema.json#/$defs/Material'
            resolved:
              $ref: '#/components/schemas/ResolvedMaterial'
    ResolvedMaterial:
      type: object
      description: |
        With `resolved=true`: the material as a renderer needs it, a Material document with
        every member of its metamaterial but Name and Extensions added where the material lacks
        it (R-META-1): the material parameters (Diffuse, Specular, ..., every map, Mapping,
        Size), which the material's own values override, and the metamaterial's own
        (DeltaMapping, SheenMapping, DoNotRescale, Overlay, Taxonomy). Values are copied as
        they are, so it is a view for reading, not a document to PUT.
      additionalProperties: false
      properties:
        Name:
          $ref: './material-index.schema.json#/$defs/Name'
        Ambient:
          $ref: './material-index.schema.json#/$defs/Unit'
        Diffuse:
          $ref: './material-index.schema.json#/$defs/Colour'
        Specular:
          $ref: './material-index.schema.json#/$defs/Colour'
        Shininess:
          type: number
          minimum: 1
        Emission:
          $ref: './material-index.schema.json#/$defs/Colour'
        Alpha:
          $ref: './material-index.schema.json#/$defs/Unit'
        DiffuseMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        RoughnessMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        MetalnessMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        NormalMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        SheenMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        AlphaMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        DiffuseDeltaMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        RoughnessDeltaMap:
          $ref: './material-index.schema.json#/$defs/TextureRef'
        Mapping:
          $ref: './material-index.schema.json#/$defs/MappingUse'
        Size:
          $ref: './material-index.schema.json#/$defs/Size'
        Metamaterial:
          $ref: './material-index.schema.json#/$defs/MetamaterialRef'
        DeltaMapping:
          $ref: './material-index.schema.json#/$defs/MappingRef'
        SheenMapping:
          $ref: './material-index.schema.json#/$defs/MappingRef'
        DoNotRescale:
          type: boolean
        Overlay:
          type: boolean
        Taxonomy:
          $ref: './material-index.schema.json#/$defs/Taxonomy'
        Extensions:
          $ref: './material-index.schema.json#/$defs/Extensions'
    MaterialPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/MaterialEntity'
        next:
          $ref: '#/components/schemas/Next'
    MetamaterialEntity:
      allOf:
        - $ref: '#/components/schemas/Entity'
        - type: object
          properties:
            kind:
              const: metamaterial
            document:
              $ref: './material-index.schema.json#/$defs/Metamaterial'
    MetamaterialPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/MetamaterialEntity'
        next:
          $ref: '#/components/schemas/Next'
    MappingEntity:
      allOf:
        - $ref: '#/components/schemas/Entity'
        - type: object
          properties:
            kind:
              const: mapping
            document:
              $ref: './material-index.schema.json#/$defs/Mapping'
    MappingPage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/MappingEntity'
        next:
          $ref: '#/components/schemas/Next'
    TextureEntity:
      allOf:
        - $ref: '#/components/schemas/Entity'
        - type: object
          properties:
            kind:
              const: texture
            document:
              $ref: './material-index.schema.json#/$defs/Texture'
    TexturePage:
      type: object
      required: [items, next]
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/TextureEntity'
        next:
          $ref: '#/components/schemas/Next'
  responses:
    MaterialStored:
      description: The material as stored now.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MaterialEntity'
    MaterialCreated:
      description: The material was created.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Location:
          $ref: '#/components/headers/Location'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MaterialEntity'
    MetamaterialStored:
      description: The metamaterial as stored now.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MetamaterialEntity'
    MetamaterialCreated:
      description: The metamaterial was created.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Location:
          $ref: '#/components/headers/Location'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MetamaterialEntity'
    MappingStored:
      description: The mapping as stored now.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MappingEntity'
    MappingCreated:
      description: The mapping was created.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Location:
          $ref: '#/components/headers/Location'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/MappingEntity'
    TextureStored:
      description: The texture as stored now.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/TextureEntity'
    TextureCreated:
      description: The texture was created.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Location:
          $ref: '#/components/headers/Location'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/TextureEntity'
    CatalogNotModified:
      description: The catalog file the browser has (If-None-Match) is current; no body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Cache-Control:
          $ref: '#/components/headers/Cache-Control'
    NotModified:
      description: The version the client has (If-None-Match) is current; no body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
    ImageNotModified:
      description: The file or derivative the client has (If-None-Match) is current; no body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Cache-Control:
          $ref: '#/components/headers/ImageCacheControl'
        Vary:
          $ref: '#/components/headers/Vary'
    DerivativeUnavailable:
      description: |
        The derivative cannot be made now: every derivative worker is busy and the queue
        (`--derive-queue`) is full (answered at once, `Retry-After: 1`), it could not be
        computed now (`Retry-After: 2`), or the server is shutting down; also the database busy
        or out of memory, as elsewhere. Try again after Retry-After.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Retry-After:
          $ref: '#/components/headers/Retry-After'
        Vary:
          $ref: '#/components/headers/Vary'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Deleted:
      description: Deleted; no body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
    BadRequest:
      description: |
        The body is not JSON (R-API-JSON) or not UTF-8 (R-API-JSON-UTF8), a query parameter is
        invalid (R-API-QUERY), a token was sent in the query string (R-API-AUTH, with a
        `WWW-Authenticate` challenge), or the path holds `%00`.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        WWW-Authenticate:
          $ref: '#/components/headers/WWW-Authenticate'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unauthorized:
      description: |
        The route needs a token and none was sent, or an unknown, expired or revoked one, or
        credentials that are not a bearer token (R-API-AUTH); also on a public route, where a
        bad token is never ignored.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        WWW-Authenticate:
          $ref: '#/components/headers/Challenge'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    MethodNotAllowed:
      description: |
        The method is not one the resource allows (R-API-METHOD); `Allow` lists those it does.
        Listed on every operation for the generated clients; it answers a request whose method
        is none of the path's operations.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Allow:
          $ref: '#/components/headers/Allow'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Options:
      description: The methods the resource allows; no body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Allow:
          $ref: '#/components/headers/Allow'
    HeadProblem:
      description: |
        The status and headers the GET's problem answer would have (`WWW-Authenticate` on 401
        and 403, `Content-Range` on 416, `Retry-After` on 503), without the
        body.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        WWW-Authenticate:
          $ref: '#/components/headers/WWW-Authenticate'
        Content-Range:
          $ref: '#/components/headers/Content-Range'
        Retry-After:
          $ref: '#/components/headers/Retry-After'
        Vary:
          $ref: '#/components/headers/Vary'
    Forbidden:
      description: The token lacks the scope, or is bound to another project (R-API-SCOPE, `insufficient_scope`).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        WWW-Authenticate:
          $ref: '#/components/headers/Challenge'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    SinceGone:
      description: |
        The changes since that revision cannot be listed completely (R-API-SINCE): deletions
        after it were pruned (`--tombstone-days`), or it is beyond the project's revision (the
        project was made again). Reload the index and sync from its `Idmat-Revision`.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NotFound:
      description: |
        No such project or entity (R-API-NOT-FOUND; also an entity of another kind than the
        path's; also a private project the caller may not read), or the name in the path is
        not a valid name (R-NAME-1, R-API-NAME-LENGTH).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    ImageNotFound:
      description: |
        No such project, texture or image (R-API-NOT-FOUND, R-NAME-1, as for NotFound), no
        image of that map to make a derivative from, or the `?v=` version asked for is not
        the current one (R-API-VERSION: the file was replaced, or the derivative's settings
        changed; read the listing for the current versioned URL).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NameTaken:
      description: The name is taken, ignoring case, by another project, or in this project by an entity of another kind (R-NAME-2).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Referenced:
      description: The entity is still referenced (R-ENT-2); `referrers` lists who refers to it.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/ReferencedProblem'
    PreconditionFailed:
      description: If-Match or If-None-Match does not hold (R-API-PRECONDITION); GET the resource again.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TooLarge:
      description: The body is larger than the route allows (R-API-BODY-SIZE); bodyless routes take none.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    UnsupportedMediaType:
      description: The body is not declared as JSON (R-API-MEDIA-TYPE), or an uploaded image is not JPEG, PNG or WebP (R-TEX-1).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Invalid:
      description: |
        The document breaks must-rules: `errors` lists every one with its JSON pointer and rule
        (R-PAR-1, R-ENT-2, R-IDX-1, R-NAME-1, R-API-NAME-LENGTH, R-API-SCHEMA, R-API-JSON-DEPTH,
        R-API-JSON-NUL, R-API-JSON-DUPLICATE, R-API-JSON-NUMBER, ...), `warnings` the
        should-rules. Nothing was changed.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/ValidationProblem'
    ImageInvalid:
      description: |
        The image breaks must-rules of its map (R-PAR-1 grey maps grey, R-TEX-1, R-TEX-3,
        R-API-IMAGE-SIZE, R-API-IMAGE-SCANS, R-API-IMAGE-METADATA, ...) or the file name is not
        the spec's (R-TEX-5):
        `errors` lists each, `warnings` the should-rules (R-TEX-2, R-TEX-6, ...); each names
        the image by its `path`. Nothing was stored.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/ImageProblem'
    DatasetInvalid:
      description: |
        The archive or the data set breaks rules: `errors` lists every problem with its
        archive `entry` and rule id (R-API-ARCHIVE-*, the index rules with a `pointer`, the
        image rules); `warnings` the should-rules found. Nothing was changed.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - type: object
                properties:
                  warnings:
                    type: array
                    items:
                      $ref: '#/components/schemas/DatasetWarning'
    DatasetFailed:
      description: The server could not read or check the archive (not the archive's fault); nothing was changed.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    ServerError:
      description: The server's own fault (a stored image it cannot read, say); nothing changed.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    HeaderTooLarge:
      description: |
        A header field is longer than 8192 bytes, or the fields of the head add up to more
        than 32768 (R-API-HEADER-SIZE, naming the longest field); the connection is closed.
        A head larger than the connection's memory (`--connection-memory`) is refused by the
        HTTP library itself, with 431 and a body that is no problem.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TargetTooLong:
      description: |
        The request target is longer than the server takes or has more than 64 query
        arguments; answered before any of it is parsed (R-API-URI-LENGTH).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unavailable:
      description: The service cannot answer now (database busy or unreachable, out of memory, or an I/O error of its storage, the write then not applied); try again after Retry-After.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Retry-After:
          $ref: '#/components/headers/Retry-After'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    InsufficientStorage:
      description: The server has no room to store this now (disk full); nothing was changed. Reads go on, and the same request succeeds once space is freed, without a restart; try again after Retry-After.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Retry-After:
          $ref: '#/components/headers/Retry-After'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    ImageStored:
      description: The image was stored (201 new, 200 replaced; Location on 201).
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Location:
          $ref: '#/components/headers/Location'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Image'
    ImageFile:
      description: |
        The image file, or the range of it asked for (206, with Content-Range, stored files
        only). A stored file's ETag is its SHA-256; a derivative's is derived from its cache key.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Accept-Ranges:
          $ref: '#/components/headers/Accept-Ranges'
        Cache-Control:
          $ref: '#/components/headers/ImageCacheControl'
        Content-Range:
          $ref: '#/components/headers/Content-Range'
        X-Image-Width:
          $ref: '#/components/headers/X-Image-Width'
        X-Image-Height:
          $ref: '#/components/headers/X-Image-Height'
        Vary:
          $ref: '#/components/headers/Vary'
      content:
        image/jpeg:
          schema:
            type: string
            contentMediaType: image/jpeg
        image/png:
          schema:
            type: string
            contentMediaType: image/png
        image/webp:
          schema:
            type: string
            contentMediaType: image/webp
    ImageFileHead:
      description: |
        The headers of the image file, without its body; or the range of it asked for (206, with Content-Range, stored files
        only). A stored file's ETag is its SHA-256; a derivative's is derived from its cache key.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        ETag:
          $ref: '#/components/headers/ETag'
        Accept-Ranges:
          $ref: '#/components/headers/Accept-Ranges'
        Cache-Control:
          $ref: '#/components/headers/ImageCacheControl'
        Content-Range:
          $ref: '#/components/headers/Content-Range'
        X-Image-Width:
          $ref: '#/components/headers/X-Image-Width'
        X-Image-Height:
          $ref: '#/components/headers/X-Image-Height'
        Vary:
          $ref: '#/components/headers/Vary'
    RangeNotSatisfiable:
      description: The Range lies outside the file (R-API-RANGE); Content-Range gives its size.
      headers:
        X-Request-Id:
          $ref: '#/components/headers/X-Request-Id'
        Content-Range:
          $ref: '#/components/headers/Content-Range'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
