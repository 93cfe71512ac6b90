openapi: 3.1.0
info:
  title: volseg REST API
  version: 1.0.0
  summary: Segment a labelled triangle mesh into single-label solid parts for 3D printing.
  description: |
    The REST/JSON face of `volseg-server` (docs/service.md, "REST"). It serves the same job
    queue as the gRPC service `volseg.v1.Segmentation`: a job submitted here is visible
    through gRPC and the other way round. JSON bodies are the proto3 JSON mapping of the
    `volseg.v1` messages with the proto field names (snake_case): 64-bit integers are
    strings, enums are their names, bytes are base64.

    With `--auth-token-file`, every `/v1` request needs `Authorization: Bearer <token>`;
    `/healthz`, `/readyz` and `/metrics` stay open. With `--tls-cert`/`--tls-key` this face
    is HTTPS. Every error is `application/problem+json` (RFC 9457) with the stable `code`
    that the gRPC face puts at the start of its messages. A path below with a method it
    does not list is `405 METHOD_NOT_ALLOWED` with an `Allow` header; an unknown path is
    `404 NO_SUCH_ROUTE`.

    CORS is off by default. With `--cors-origin ORIGIN` (an origin, or `*`) every answer
    carries `Access-Control-Allow-Origin: ORIGIN` and `Access-Control-Expose-Headers`
    (Location, ETag, Content-Range, Content-Disposition, Retry-After,
    X-Volseg-Part-Sha256), and `OPTIONS` on any of these paths is the preflight: 204 with
    `Access-Control-Allow-Methods`, `-Allow-Headers` (Authorization, Content-Type,
    Idempotency-Key, Range, If-Range, Last-Event-ID) and `-Max-Age: 600`.
  license:
    name: AGPL-3.0-or-later
    identifier: AGPL-3.0-or-later
servers:
  - url: http://127.0.0.1:8080
    description: volseg-server --http-listen 127.0.0.1:8080
tags:
  - name: jobs
    description: Submit, inspect, cancel and watch segmentation jobs.
  - name: results
    description: The report and the part meshes of a job that SUCCEEDED.
  - name: operations
    description: Probes and metrics for operators.
security:
  - bearer: []
paths:
  /v1/jobs:
    post:
      tags: [jobs]
      operationId: submitJob
      summary: Submit a mesh
      description: |
        The body is the mesh: STL, PLY, OBJ (no MTL), OFF, 3MF or Draco, named by
        `input_format` (which wins over any `Content-Type`, such as the form type
        `curl --data-binary` sends), else by `Content-Type`, or recognised from its bytes
        (`application/octet-stream`); any other type is 415. The body is read as it
        arrives (chunked too) and refused with 413 once it passes `--max-upload-mb`; a
        `Content-Length` over it is refused before a byte is read (also in answer to
        `Expect: 100-continue`), and the connection closes after that answer. Or `multipart/form-data` with a part `mesh` (its file
        name names the format) and an optional part `options` (JSON). Options come from the
        JSON (`options` query parameter or part) and then from one query parameter per
        field of `SegmentOptions`, by its path: `discretize.target_tets=3000`,
        `partition.proposal=rbf`, `smoothing.method=fairing`, `extraction.max_splits=4`,
        `seed=7`, `verify=false`.

        The job exists once the answer is `202`: the upload was decoded, is under the
        server's limits and passed the cheap validation (everything but the
        self-intersection test, which the worker runs).
      parameters:
        - $ref: '#/components/parameters/IdempotencyKey'
        - name: options
          in: query
          description: SegmentOptions as JSON (proto3 JSON mapping); query fields override it.
          schema:
            type: string
          example: '{"discretize":{"target_tets":"30000"}}'
        - name: input_format
          in: query
          description: The body's format; overrides Content-Type. `auto` recognises it from the bytes.
          schema:
            type: string
            enum: [stl, ply, obj, off, 3mf, drc, draco, auto]
        - name: input_name
          in: query
          description: The input's file name in report.json (default `upload.<format>`).
          schema:
            type: string
            maxLength: 1024
        - name: client_label
          in: query
          description: Free text kept with the job (at most 256 bytes).
          schema:
            type: string
            maxLength: 256
        - name: discretize.target_tets
          in: query
          description: Approximate number of tetrahedra (CLI --target-tets). Any other SegmentOptions field works the same way.
          schema:
            type: integer
            minimum: 1
        - name: discretize.max_edge_mm
          in: query
          description: Tet edge length in mm; > 0 overrides target_tets.
          schema:
            type: number
            minimum: 0
        - name: discretize.radius_edge_ratio
          in: query
          description: TetGen -q quality bound (CLI --radius-edge-ratio); larger adds fewer Steiner points near the surface, so fewer tets beyond target_tets. Unset means the core default, 1.6.
          schema:
            type: number
            minimum: 1.1
            maximum: 100
        - name: partition.proposal
          in: query
          description: Proposal method.
          schema:
            type: string
            enum: [harmonic, rbf, PROPOSAL_HARMONIC, PROPOSAL_RBF]
        - name: partition.interface
          in: query
          description: Interfaces from the harmonic fields (CLI --interface); staircase (default) or level_set.
          schema:
            type: string
            enum: [staircase, level_set, INTERFACE_STAIRCASE, INTERFACE_LEVEL_SET]
        - name: partition.thin_walls
          in: query
          description: The partition's thickness step, growing each part to the minimum thickness under its paint (CLI --thin-walls on|off; default true).
          schema:
            type: boolean
        - name: smoothing.method
          in: query
          description: Interface smoothing (CLI --smoothing).
          schema:
            type: string
            enum: [de, fairing, none, SMOOTHING_DE, SMOOTHING_FAIRING, SMOOTHING_NONE]
        - name: smoothing.min_thickness_mm
          in: query
          description: Minimum wall thickness in mm (CLI --min-thickness).
          schema:
            type: number
            minimum: 0
        - name: extraction.enabled
          in: query
          description: Plan the assembly, splitting locked parts (CLI --extraction on|off).
          schema:
            type: boolean
        - name: extraction.max_splits
          in: query
          description: Most bi-splits over the whole job (CLI --max-splits).
          schema:
            type: integer
            minimum: 0
            maximum: 10000
        - name: extraction.min_edge_mm
          in: query
          description: After the plan, collapse edges the cuts left shorter than this, in mm (CLI --min-edge; default 0.002; 0 keeps them).
          schema:
            type: number
            minimum: 0
        - name: extraction.flips
          in: query
          description: Let those collapses flip tets inside one part (CLI --flips on|off; default true).
          schema:
            type: boolean
        - name: extraction.trim
          in: query
          description: Before splitting a locked part, cut it to the convex hull of its painting (CLI --trim on|off; default true).
          schema:
            type: boolean
        - name: seed
          in: query
          description: Seed of every random choice.
          schema:
            type: integer
            minimum: 0
        - name: verify
          in: query
          description: Run the independent checks on the final parts.
          schema:
            type: boolean
        - name: part_format
          in: query
          description: Part file format named in the report.
          schema:
            type: string
            enum: [stl, ply, obj, 3mf, draco, off]
      requestBody:
        required: true
        content:
          application/x-draco:
            schema:
              type: string
              format: binary
          model/stl:
            schema:
              type: string
              format: binary
          model/3mf:
            schema:
              type: string
              format: binary
          model/obj:
            schema:
              type: string
          application/x-ply:
            schema:
              type: string
              format: binary
          model/x-off:
            schema:
              type: string
          application/octet-stream:
            schema:
              type: string
              format: binary
          multipart/form-data:
            schema:
              type: object
              required: [mesh]
              properties:
                mesh:
                  type: string
                  format: binary
                options:
                  type: string
                  description: SegmentOptions as JSON.
      responses:
        '202':
          description: Accepted; the job is QUEUED.
          headers:
            Location:
              $ref: '#/components/headers/Location'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '200':
          description: The retained job with this Idempotency-Key; the body was not read.
          headers:
            Location:
              $ref: '#/components/headers/Location'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMedia'
        '503':
          $ref: '#/components/responses/Unavailable'
    get:
      tags: [jobs]
      operationId: listJobs
      summary: List jobs
      description: In creation order, without results.
      parameters:
        - name: page_size
          in: query
          description: 1 … 500 (0 or none → 50, more → 500).
          schema:
            type: integer
            minimum: 0
        - name: page_token
          in: query
          description: next_page_token of the previous page.
          schema:
            type: string
        - name: state
          in: query
          description: Only jobs in these states (repeat the parameter for several).
          style: form
          explode: true
          schema:
            type: array
            items:
              $ref: '#/components/schemas/JobState'
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ListJobsResponse'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthenticated'
  /v1/jobs/{id}:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJob
      summary: Get a job
      description: The job with its result (SUCCEEDED) or error (FAILED, CANCELLED).
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
  /v1/jobs/{id}:cancel:
    parameters:
      - $ref: '#/components/parameters/JobId'
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a job
      description: |
        QUEUED → CANCELLED at once; RUNNING → `cancel_requested`, CANCELLED within about a
        second; a finished job is returned unchanged. No body is needed (nor a
        `Content-Length`); one that is sent (at most 64 KiB) is ignored.
      responses:
        '200':
          description: The job after the request.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Job'
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
        '413':
          $ref: '#/components/responses/TooLarge'
  /v1/jobs/{id}/events:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: watchJob
      summary: Watch a job (server-sent events)
      description: |
        `text/event-stream`: the current state first, then every state change (`event: state`)
        and progress step (`event: progress`, coalesced to ≥ 1 % and ≥ 100 ms); `data` is a
        JobEvent as JSON. The stream ends after the final state, whose event carries the result
        or the error. Idle streams get a comment line every 2 s. At most `--http-threads`
        minus 2 streams are open at once. A request with `Last-Event-ID` (an EventSource
        reconnecting after the stream ended) for a job in a final state is answered 204:
        EventSource stops reconnecting on a 204.
      parameters:
        - name: Last-Event-ID
          in: header
          description: Sent by EventSource when it reconnects; only its presence is used.
          schema:
            type: string
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              schema:
                type: string
                description: 'Events "id: n", "event: state|progress", "data: <JobEvent JSON>".'
                contentMediaType: application/json
                contentSchema:
                  $ref: '#/components/schemas/JobEvent'
              example: |
                id: 1
                event: state
                data: {"job_id":"j-000001-4f2a","state":"QUEUED","stage":"queued","progress":0}
        '204':
          description: The job is final and the client had its stream (Last-Event-ID); nothing more will come.
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '404':
          $ref: '#/components/responses/NotFound'
        '410':
          $ref: '#/components/responses/Gone'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/jobs/{id}/report:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [results]
      operationId: getReport
      summary: The job's report.json
      description: The document `volseg segment` writes (docs/report.md).
      responses:
        '200':
          description: report.json.
          content:
            application/json:
              schema:
                type: object
                additionalProperties: true
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '410':
          $ref: '#/components/responses/Gone'
  /v1/jobs/{id}/parts/{n}:
    parameters:
      - $ref: '#/components/parameters/JobId'
      - name: n
        in: path
        required: true
        description: The part's index (0-based), as in result.parts.
        schema:
          type: integer
          minimum: 0
    get:
      tags: [results]
      operationId: getPart
      summary: One part mesh
      description: |
        Draco as stored (float32 positions, not quantized), or converted to binary STL or
        3MF. Single byte ranges (`Range: bytes=a-b`, `a-`, `-n`) are honoured; `If-Range` with
        the ETag. The ETag is the SHA-256 of the bytes in this format (for Draco: the
        `sha256` of the part's PartInfo).
      parameters:
        - name: format
          in: query
          description: The file format of the answer.
          schema:
            type: string
            enum: [drc, draco, stl, 3mf]
            default: drc
        - name: Range
          in: header
          description: One byte range.
          schema:
            type: string
          example: bytes=0-1023
        - name: If-Range
          in: header
          description: Apply Range only when the ETag still matches.
          schema:
            type: string
      responses:
        '200':
          description: The whole part.
          headers:
            ETag:
              $ref: '#/components/headers/ETag'
            Accept-Ranges:
              $ref: '#/components/headers/AcceptRanges'
          content:
            application/x-draco:
              schema:
                type: string
                format: binary
            model/stl:
              schema:
                type: string
                format: binary
            model/3mf:
              schema:
                type: string
                format: binary
        '206':
          description: The requested range.
          headers:
            Content-Range:
              description: bytes first-last/size
              schema:
                type: string
            ETag:
              $ref: '#/components/headers/ETag'
          content:
            application/x-draco:
              schema:
                type: string
                format: binary
            model/stl:
              schema:
                type: string
                format: binary
            model/3mf:
              schema:
                type: string
                format: binary
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthenticated'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '410':
          $ref: '#/components/responses/Gone'
        '416':
          description: The range is outside the part; Content-Range is `bytes */size`.
          headers:
            Content-Range:
              description: bytes */size
              schema:
                type: string
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /healthz:
    get:
      tags: [operations]
      operationId: liveness
      summary: Liveness
      description: 200 while the process answers HTTP.
      security: []
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /readyz:
    get:
      tags: [operations]
      operationId: readiness
      summary: Readiness
      description: 200 while the server accepts jobs; 503 once it is shutting down, or while its job store (Redis) is unreachable.
      security: []
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
        '503':
          $ref: '#/components/responses/Unavailable'
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics
      description: The text exposition format (docs/service.md, "Metrics", lists the series).
      security: []
      responses:
        '200':
          description: The metrics.
          content:
            text/plain:
              schema:
                type: string
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: The content of --auth-token-file; only when the server was started with it.
  parameters:
    JobId:
      name: id
      in: path
      required: true
      description: The job id the server assigned.
      schema:
        type: string
    IdempotencyKey:
      name: Idempotency-Key
      in: header
      description: |
        At most 128 bytes. While a job with this key is retained, the same key returns it
        (200) without reading the body; with other options it is 409 IDEMPOTENCY_KEY_REUSED.
        Shared with the gRPC header's idempotency_key.
      schema:
        type: string
        maxLength: 128
  headers:
    Location:
      description: /v1/jobs/{id} of the job.
      schema:
        type: string
    ETag:
      description: Quoted SHA-256 (hex) of the bytes in this format.
      schema:
        type: string
    AcceptRanges:
      description: bytes
      schema:
        type: string
    RetryAfter:
      description: Seconds after which a retry may succeed.
      schema:
        type: integer
    WwwAuthenticate:
      description: Bearer realm="volseg"
      schema:
        type: string
  responses:
    BadRequest:
      description: |
        A malformed request or option (BAD_REQUEST, INVALID_OPTION), an undecodable upload
        (PARSE_ERROR) or an invalid mesh (OPEN_BOUNDARY, NON_MANIFOLD_EDGE, … with what is
        wrong and where).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unauthenticated:
      description: Missing or wrong bearer token (UNAUTHENTICATED).
      headers:
        WWW-Authenticate:
          $ref: '#/components/headers/WwwAuthenticate'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NotFound:
      description: No such job (JOB_NOT_FOUND), part (PART_NOT_FOUND) or route (NO_SUCH_ROUTE).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Gone:
      description: The job was evicted by the retention policy (JOB_EVICTED).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Conflict:
      description: |
        The job is not in the state the call needs (JOB_NOT_READY), or an Idempotency-Key was
        reused with other options (IDEMPOTENCY_KEY_REUSED).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TooLarge:
      description: Over --max-upload-mb (UPLOAD_TOO_LARGE) or --max-faces (TOO_LARGE).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    UnsupportedMedia:
      description: |
        A Content-Type or input_format the server does not read (UNSUPPORTED_MEDIA_TYPE), or a
        body in no format it recognises.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unavailable:
      description: The queue is full (QUEUE_FULL), too many event streams (TOO_MANY_STREAMS), the server is shutting down (SHUTTING_DOWN) or its job store (Redis) is unreachable (STORE_UNAVAILABLE); retry later.
      headers:
        Retry-After:
          $ref: '#/components/headers/RetryAfter'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
  schemas:
    Problem:
      type: object
      description: RFC 9457 problem details.
      required: [type, title, status, detail, code]
      properties:
        type:
          type: string
          description: urn:volseg:problem:<code>
        title:
          type: string
          description: Fixed per code.
        status:
          type: integer
          description: The HTTP status.
        detail:
          type: string
          description: What is wrong and where (counts, first offending indices).
        code:
          type: string
          description: The stable code name, as at the start of the gRPC message.
          examples: [OPEN_BOUNDARY, QUEUE_FULL, JOB_NOT_FOUND]
        instance:
          type: string
          description: The request path.
    Health:
      type: object
      required: [status]
      properties:
        status:
          type: string
          enum: [ok, ready]
    JobState:
      type: string
      enum: [QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED]
    Uint64:
      type: string
      pattern: '^[0-9]+$'
      description: A 64-bit unsigned integer (a string in proto3 JSON).
    SegmentOptions:
      type: object
      description: volseg.v1.SegmentOptions (proto/volseg/v1/options.proto); unset fields take the core's defaults.
      additionalProperties: true
      properties:
        validate:
          type: object
          properties:
            max_labels:
              type: integer
            check_self_intersections:
              type: boolean
            allow_single_label:
              type: boolean
            repair:
              type: boolean
        discretize:
          type: object
          properties:
            target_tets:
              $ref: '#/components/schemas/Uint64'
            max_edge_mm:
              type: number
            radius_edge_ratio:
              type: number
              minimum: 1.1
              maximum: 100
        partition:
          type: object
          properties:
            proposal:
              type: string
              enum: [PROPOSAL_UNSPECIFIED, PROPOSAL_HARMONIC, PROPOSAL_RBF]
            rbf_max_points:
              type: integer
            thin_walls:
              type: boolean
            interface:
              type: string
              enum: [INTERFACE_UNSPECIFIED, INTERFACE_STAIRCASE, INTERFACE_LEVEL_SET]
        smoothing:
          type: object
          properties:
            method:
              type: string
              enum: [SMOOTHING_UNSPECIFIED, SMOOTHING_DE, SMOOTHING_FAIRING, SMOOTHING_NONE]
            min_thickness_mm:
              type: number
              minimum: 0
        extraction:
          type: object
          properties:
            enabled:
              type: boolean
            max_splits:
              type: integer
              minimum: 0
              maximum: 10000
            min_edge_mm:
              type: number
              minimum: 0
            flips:
              type: boolean
            trim:
              type: boolean
        clearance_mm:
          type: number
          minimum: 0
        seed:
          $ref: '#/components/schemas/Uint64'
        verify:
          type: boolean
        part_format:
          type: string
    JobError:
      type: object
      properties:
        grpc_code:
          type: integer
          description: The gRPC status code this error maps to.
        code:
          type: string
          description: The core's or the service's code name.
        message:
          type: string
    PartInfo:
      type: object
      properties:
        index:
          type: integer
        label:
          type: integer
        label_name:
          type: string
        color:
          type: string
          description: '#rrggbbaa'
        file_name:
          type: string
        vertices:
          $ref: '#/components/schemas/Uint64'
        faces:
          $ref: '#/components/schemas/Uint64'
        volume_mm3:
          type: number
        draco_bytes:
          $ref: '#/components/schemas/Uint64'
        sha256:
          type: string
          format: byte
          description: SHA-256 of the Draco bytes, base64.
    JobResult:
      type: object
      properties:
        report_json:
          type: string
          description: report.json as text (also GET /v1/jobs/{id}/report).
        parts:
          type: array
          items:
            $ref: '#/components/schemas/PartInfo'
        tets:
          $ref: '#/components/schemas/Uint64'
        verified:
          type: boolean
        verify_message:
          type: string
        warnings:
          type: array
          items:
            type: string
        pipeline_seconds:
          type: number
    Job:
      type: object
      description: volseg.v1.Job.
      required: [id, state]
      properties:
        id:
          type: string
        state:
          $ref: '#/components/schemas/JobState'
        client_label:
          type: string
        idempotency_key:
          type: string
        input_name:
          type: string
        options:
          $ref: '#/components/schemas/SegmentOptions'
        input_bytes:
          $ref: '#/components/schemas/Uint64'
        input_faces:
          $ref: '#/components/schemas/Uint64'
        stage:
          type: string
        progress:
          type: number
          minimum: 0
          maximum: 1
        cancel_requested:
          type: boolean
        create_time:
          type: string
          format: date-time
        start_time:
          type: string
          format: date-time
        end_time:
          type: string
          format: date-time
        error:
          $ref: '#/components/schemas/JobError'
        result:
          $ref: '#/components/schemas/JobResult'
        queue_position:
          type: integer
    JobEvent:
      type: object
      description: volseg.v1.JobEvent, the data of one server-sent event.
      properties:
        job_id:
          type: string
        state:
          $ref: '#/components/schemas/JobState'
        stage:
          type: string
        progress:
          type: number
        message:
          type: string
        error:
          $ref: '#/components/schemas/JobError'
        result:
          $ref: '#/components/schemas/JobResult'
        time:
          type: string
          format: date-time
    ListJobsResponse:
      type: object
      properties:
        jobs:
          type: array
          items:
            $ref: '#/components/schemas/Job'
        next_page_token:
          type: string
          description: Empty on the last page.
