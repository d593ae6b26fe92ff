openapi: 3.1.0
info:
  title: OneLamp
  summary: Single-LED visible-light indoor positioning
  description: 'OneLamp locates a phone camera from one ceiling LED lamp: the lamp''s identity (decoded
    from its

    rolling-shutter stripes) and its pixel features, against a surveyed lamp database.

    Conventions, frames and units: docs/conventions.md; algorithms: docs/algorithms.md; the stable

    contract and the API guide: docs/api.md (in the repository).

    Authentication: `X-API-Key`. Errors: RFC 9457 problem+json.

    '
  version: 1.0.0
paths:
  /healthz:
    get:
      tags:
      - health
      summary: The process is up and can serve
      operationId: healthz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
        '429':
          description: Too many requests
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: 'Not live: every request slot has been held too long, none released'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /readyz:
    get:
      tags:
      - health
      summary: The database answers
      operationId: readyz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
        '429':
          description: Too many requests
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: 'Not ready: the database does not answer'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/buildings:
    post:
      tags:
      - buildings
      summary: Create Building
      operationId: createBuilding
      security:
      - APIKeyHeader:
        - survey
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BuildingCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BuildingOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Already exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: &id001
              description: Seconds to wait before retrying.
              schema:
                type: integer
                minimum: 1
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      parameters:
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
    get:
      tags:
      - buildings
      summary: List Buildings
      operationId: listBuildings
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BuildingPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}:
    get:
      tags:
      - buildings
      summary: Get Building
      operationId: getBuilding
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-None-Match
        in: header
        required: false
        description: 'ETags (or *): answered 304 without a body when one matches.'
        schema:
          type: string
          maxLength: 1000
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BuildingOut'
          headers:
            ETag: &id002
              description: 'The resource''s version: send it as If-Match to change the resource, or as
                If-None-Match to be answered 304 while it has not changed.'
              schema:
                type: string
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '304':
          description: 'Not modified: If-None-Match matched the ETag'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    patch:
      tags:
      - buildings
      summary: Patch Building
      operationId: patchBuilding
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BuildingPatch'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BuildingOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    delete:
      tags:
      - buildings
      summary: Delete Building
      operationId: deleteBuilding
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/levels:
    post:
      tags:
      - buildings
      summary: Create Level
      operationId: createLevel
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LevelCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LevelOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Already exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    get:
      tags:
      - buildings
      summary: List Levels
      operationId: listLevels
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LevelPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/levels/{ordinal}:
    get:
      tags:
      - buildings
      summary: Get Level
      operationId: getLevel
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-None-Match
        in: header
        required: false
        description: 'ETags (or *): answered 304 without a body when one matches.'
        schema:
          type: string
          maxLength: 1000
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LevelOut'
          headers:
            ETag: *id002
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '304':
          description: 'Not modified: If-None-Match matched the ETag'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    patch:
      tags:
      - buildings
      summary: Patch Level
      operationId: patchLevel
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LevelPatch'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LevelOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    delete:
      tags:
      - buildings
      summary: Delete Level
      operationId: deleteLevel
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/lamps:
    post:
      tags:
      - lamps
      summary: Create Lamp
      operationId: createLamp
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LampCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LampOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Already exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    get:
      tags:
      - lamps
      summary: List Lamps
      operationId: listLamps
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LampPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/lamps:import:
    post:
      tags:
      - lamps
      summary: Import lamps from a JSON list or CSV, all or nothing
      operationId: importLamps
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: mode
        in: query
        required: false
        schema:
          enum:
          - create
          - upsert
          type: string
          default: create
          title: Mode
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImportReport'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: array
              items:
                $ref: '#/components/schemas/LampCreate'
          text/csv:
            schema:
              type: string
            example: 'lamp_id,level,x,y,z,diameter_m,scheme,frequency_hz,duty

              L-1,0,1.0,2.0,2.8,0.15,pwm,2000,0.5

              '
          application/geo+json:
            schema:
              type: object
              description: a FeatureCollection of lamps
  /v1/buildings/{building_id}/lamps/{lamp_id}:
    get:
      tags:
      - lamps
      summary: Get Lamp
      operationId: getLamp
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: If-None-Match
        in: header
        required: false
        description: 'ETags (or *): answered 304 without a body when one matches.'
        schema:
          type: string
          maxLength: 1000
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LampOut'
          headers:
            ETag: *id002
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '304':
          description: 'Not modified: If-None-Match matched the ETag'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    put:
      tags:
      - lamps
      summary: Replace Lamp
      operationId: replaceLamp
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LampPut'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LampOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    patch:
      tags:
      - lamps
      summary: Patch Lamp
      operationId: patchLamp
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LampPatch'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LampOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    delete:
      tags:
      - lamps
      summary: Delete Lamp
      operationId: deleteLamp
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/cameras:
    post:
      tags:
      - cameras
      summary: Create Camera
      operationId: createCamera
      security:
      - APIKeyHeader:
        - survey
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CameraCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CameraOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Already exists
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      parameters:
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
    get:
      tags:
      - cameras
      summary: List Cameras
      operationId: listCameras
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CameraPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/cameras/{camera_id}:
    get:
      tags:
      - cameras
      summary: Get Camera
      operationId: getCamera
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: camera_id
        in: path
        required: true
        schema:
          type: string
          title: Camera Id
      - name: If-None-Match
        in: header
        required: false
        description: 'ETags (or *): answered 304 without a body when one matches.'
        schema:
          type: string
          maxLength: 1000
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CameraOut'
          headers:
            ETag: *id002
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '304':
          description: 'Not modified: If-None-Match matched the ETag'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    put:
      tags:
      - cameras
      summary: Replace Camera
      operationId: replaceCamera
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: camera_id
        in: path
        required: true
        schema:
          type: string
          title: Camera Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CameraPut'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CameraOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    delete:
      tags:
      - cameras
      summary: Delete Camera
      operationId: deleteCamera
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: camera_id
        in: path
        required: true
        schema:
          type: string
          title: Camera Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/lamps/{lamp_id}/references:
    post:
      tags:
      - calibration
      summary: Store a reference observation (features, or a frame) for Chen's calibration
      description: 'JSON features, or multipart ``image`` + ``meta``: the frame pipeline then measures
        the

        lamp''s centre and beacon (server/calibrations/reference_frames.py).'
      operationId: addReference
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ReferenceOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The signal matches more than one lamp
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              additionalProperties: false
              properties:
                receiver_position:
                  $ref: '#/components/schemas/Point3'
                center_px:
                  items:
                    maximum: 100000.0
                    minimum: -100000.0
                    type: number
                  maxItems: 2
                  minItems: 2
                  title: Center Px
                  type: array
                beacon_px:
                  items:
                    maximum: 100000.0
                    minimum: -100000.0
                    type: number
                  maxItems: 2
                  minItems: 2
                  title: Beacon Px
                  type: array
                camera_id:
                  pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
                  title: Camera Id
                  type: string
                rotated_from:
                  anyOf:
                  - maxLength: 40
                    minLength: 1
                    type: string
                  - type: 'null'
                  title: Rotated From
              required:
              - receiver_position
              - center_px
              - beacon_px
              - camera_id
              title: ReferenceCreate
              type: object
          multipart/form-data:
            schema:
              type: object
              required:
              - image
              - meta
              properties:
                image:
                  type: string
                  format: binary
                  contentMediaType: application/octet-stream
                  description: 'The reference frame: JPEG, PNG or WebP, at the camera profile''s size
                    (or that turned by 90°).'
                meta:
                  type: string
                  description: 'JSON: camera_id, receiver_position and optional rotated_from (the JSON
                    body without center_px and beacon_px, which the frame pipeline measures).'
              additionalProperties: false
    get:
      tags:
      - calibration
      summary: List References
      operationId: listReferences
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ReferencePage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/calibrations:
    post:
      tags:
      - calibration
      summary: Chen et al.'s optical-centre and scale calibration from three references
      operationId: createCalibration
      security:
      - APIKeyHeader:
        - survey
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CalibrationCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CalibrationOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      parameters:
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
    get:
      tags:
      - calibration
      summary: List Calibrations
      operationId: listCalibrations
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Building Id
      - name: lamp_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Lamp Id
      - name: camera_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Camera Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CalibrationPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/keys:
    post:
      tags:
      - keys
      summary: Create Key
      operationId: createKey
      security:
      - APIKeyHeader:
        - admin
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/KeyCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/KeyCreated'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      parameters:
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
    get:
      tags:
      - keys
      summary: List Keys
      operationId: listKeys
      security:
      - APIKeyHeader:
        - admin
      parameters:
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/KeyPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/keys/{key_id}:
    delete:
      tags:
      - keys
      summary: Revoke Key
      operationId: revokeKey
      security:
      - APIKeyHeader:
        - admin
      parameters:
      - name: key_id
        in: path
        required: true
        schema:
          type: string
          title: Key Id
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/audit:
    get:
      tags:
      - keys
      summary: 'Admin and survey writes: who, what, when (newest first)'
      description: Records older than `ONELAMP_AUDIT_RETENTION_DAYS` are never listed. `since` is inclusive,
        `until` exclusive.
      operationId: listAudit
      security:
      - APIKeyHeader:
        - admin
      parameters:
      - name: key_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Key Id
      - name: building_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Building Id
      - name: method
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - POST
            - PUT
            - PATCH
            - DELETE
            type: string
          - type: 'null'
          title: Method
      - name: status
        in: query
        required: false
        schema:
          anyOf:
          - type: integer
            maximum: 599
            minimum: 100
          - type: 'null'
          title: Status
      - name: since
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Since
      - name: until
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Until
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/AuditPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/locate:
    post:
      tags:
      - locate
      summary: Position from the features a phone extracted
      operationId: locate
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: X-Device-ID
        in: header
        required: false
        schema:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9._:-]{1,64}$
          - type: 'null'
          description: Optional pseudonymous id of the app installation, for the building's fix log and
            its erasure (DELETE /v1/devices/{device_id}/fixes). Only its HMAC-SHA256 under a server secret
            is stored.
          title: X-Device-Id
        description: Optional pseudonymous id of the app installation, for the building's fix log and
          its erasure (DELETE /v1/devices/{device_id}/fixes). Only its HMAC-SHA256 under a server secret
          is stored.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LocateRequest'
            examples:
              beacon:
                summary: 'One lamp and its beacon: a level phone at (0.2, 0.3, 0.0) m'
                description: The demo's ITF lamp L-ITF-47 and its beacon, 2 m above the phone, as the
                  README's first call. `all` returns every algorithm these features allow; the answer
                  is `beacon-linear`'s.
                value:
                  building_id: demo
                  camera_id: demo-phone
                  observations:
                  - signal:
                      scheme: itf
                      code: '47'
                    center_px:
                    - 2615.15
                    - 1916.6
                    beacon_px:
                    - 2766.92
                    - 1916.6
                    rss: 4.18e-06
                    ellipse:
                      center_px:
                      - 2615.15
                      - 1916.6
                      major_px: 249.97
                      minor_px: 249.97
                  orientation:
                    euler_deg:
                      yaw: 0
                      pitch: 0
                      roll: 0
                  algorithm: all
              two-lamps:
                summary: 'Two lamps in view: a level phone at (1.5, 0.6, 0.0) m'
                description: 'Both demo lamps'' centres, one named by its ITF code and one by its PWM
                  frequency, with the phone''s orientation: `multi-lamp`.'
                value:
                  building_id: demo
                  camera_id: demo-phone
                  observations:
                  - signal:
                      scheme: itf
                      code: '47'
                    center_px:
                    - 294.0
                    - 1380.95
                  - signal:
                      scheme: pwm
                      frequency_hz: 2000
                    center_px:
                    - 3865.0
                    - 1380.95
                  orientation:
                    euler_deg:
                      yaw: 0
                      pitch: 0
                      roll: 0
                  algorithm: multi-lamp
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LocateResponse'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The signal matches more than one lamp
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Insufficient inputs for the algorithm
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      x-onelamp-retry-safe: true
  /v1/locate/frame:
    post:
      tags:
      - locate
      summary: Position from an uploaded frame (JPEG, PNG or WebP)
      operationId: locateFrame
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: X-Device-ID
        in: header
        required: false
        schema:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9._:-]{1,64}$
          - type: 'null'
          description: Optional pseudonymous id of the app installation, for the building's fix log and
            its erasure (DELETE /v1/devices/{device_id}/fixes). Only its HMAC-SHA256 under a server secret
            is stored.
          title: X-Device-Id
        description: Optional pseudonymous id of the app installation, for the building's fix log and
          its erasure (DELETE /v1/devices/{device_id}/fixes). Only its HMAC-SHA256 under a server secret
          is stored.
      - name: X-Frame-Meta
        in: header
        required: false
        description: 'FrameMeta as JSON (UTF-8, one line, at most 8192 characters): required when the
          body is the frame itself (image/jpeg, image/png, image/webp), refused with a multipart body.'
        schema:
          type: string
          maxLength: 8192
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LocateResponse'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The signal matches more than one lamp
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: No lamp or no readable signal
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          image/jpeg:
            schema:
              type: string
              format: binary
          image/png:
            schema:
              type: string
              format: binary
          image/webp:
            schema:
              type: string
              format: binary
          multipart/form-data:
            schema:
              type: object
              required:
              - image
              - meta
              properties:
                image:
                  type: string
                  format: binary
                  contentMediaType: application/octet-stream
                  description: 'The camera frame: JPEG, PNG or WebP'
                meta:
                  type: string
                  description: 'FrameMeta as JSON: the locate request without observations'
              additionalProperties: false
            examples:
              demo-frame:
                summary: The frame `onelamp demo-frame` renders, with the demo's camera
                description: '`image` is the JPEG file (`-F image=@demo-frame.jpg`); `meta` the locate
                  request without observations, as JSON text. The answer is the phone''s position, (0.2,
                  0.3, 0.0) m, and the `features` the pipeline measured.'
                value:
                  image: demo-frame.jpg (binary)
                  meta: '{"building_id": "demo", "camera_id": "demo-phone"}'
      x-onelamp-retry-safe: true
  /v1/buildings/{building_id}/survey:check:
    get:
      tags:
      - survey
      summary: Check a building's lamp survey for what would hurt positioning
      operationId: checkSurvey
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: receiver_height_m
        in: query
        required: false
        schema:
          type: number
          maximum: 10
          minimum: 0
          description: Camera height above each level's floor, metres.
          default: 1.0
          title: Receiver Height M
        description: Camera height above each level's floor, metres.
      - name: footprint_margin_m
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            maximum: 10000.0
            exclusiveMinimum: 0
          - type: 'null'
          description: 'How far beyond its level''s other lamps a lamp may lie; default: max(3 m, twice
            the level''s median lamp spacing).'
          title: Footprint Margin M
        description: 'How far beyond its level''s other lamps a lamp may lie; default: max(3 m, twice
          the level''s median lamp spacing).'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SurveyCheckOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/lamps:export:
    get:
      tags:
      - survey
      summary: Export the building's lamps as JSON, CSV or GeoJSON (importable as they are)
      operationId: exportLamps
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: format
        in: query
        required: false
        schema:
          enum:
          - json
          - csv
          - geojson
          type: string
          default: json
          title: Format
      - name: crs
        in: query
        required: false
        schema:
          enum:
          - local
          - wgs84
          type: string
          description: 'GeoJSON coordinates: the building''s frame (served as application/json, since
            RFC 7946 GeoJSON is WGS84 only), or WGS84 lon/lat/alt (application/geo+json).'
          default: local
          title: Crs
        description: 'GeoJSON coordinates: the building''s frame (served as application/json, since RFC
          7946 GeoJSON is WGS84 only), or WGS84 lon/lat/alt (application/geo+json).'
      responses:
        '200':
          description: The building's lamps
          content:
            application/json:
              schema:
                oneOf:
                - type: array
                  items:
                    $ref: '#/components/schemas/LampCreate'
                - type: object
                  description: 'format=geojson, crs=local: a FeatureCollection in the building''s frame
                    (not RFC 7946 GeoJSON).'
            text/csv:
              schema:
                type: string
            application/geo+json:
              schema:
                type: object
                description: 'format=geojson, crs=wgs84: RFC 7946 GeoJSON.'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/georeference:
    put:
      tags:
      - survey
      summary: 'Set the building''s georeference: origin and rotation, or fitted control points'
      operationId: putGeoreference
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/GeoreferenceSet'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/GeoreferenceOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/buildings/{building_id}/georeference:test:
    post:
      tags:
      - survey
      summary: Convert points local -> WGS84 and back with the building's (or a candidate) georeference
      operationId: testGeoreference
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/GeoreferenceTest'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/GeoreferenceTestOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/buildings/{building_id}/lamps/{lamp_id}/rss-model:fit:
    post:
      tags:
      - survey
      summary: Fit the lamp's RSS model to a photodiode survey (log-space least squares)
      operationId: fitRssModel
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: lamp_id
        in: path
        required: true
        schema:
          type: string
          title: Lamp Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RssFitRequest'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RssFitOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/cameras/{camera_id}/intrinsics:calibrate:
    post:
      tags:
      - cameras
      summary: Calibrate the camera's intrinsics and distortion from checkerboard views
      operationId: calibrateIntrinsics
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: camera_id
        in: path
        required: true
        schema:
          type: string
          title: Camera Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/IntrinsicsOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required:
              - image
              - meta
              properties:
                image:
                  type: array
                  items:
                    type: string
                    format: binary
                    contentMediaType: application/octet-stream
                  description: Views of the board, JPEG, PNG or WebP.
                meta:
                  type: string
                  maxLength: 10000
                  description: 'JSON: the board (IntrinsicsMeta).'
              additionalProperties: false
  /v1/cameras/{camera_id}/row-time:calibrate:
    post:
      tags:
      - cameras
      summary: Calibrate the rolling-shutter row time from frames of PWM lamps
      operationId: calibrateRowTime
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: camera_id
        in: path
        required: true
        schema:
          type: string
          title: Camera Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RowTimeOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required:
              - image
              - meta
              properties:
                image:
                  type: array
                  items:
                    type: string
                    format: binary
                    contentMediaType: application/octet-stream
                  description: Frames of PWM lamps, JPEG, PNG or WebP.
                meta:
                  type: string
                  maxLength: 10000
                  description: 'JSON: the known frequencies (RowTimeMeta).'
              additionalProperties: false
  /v1/tracks:
    post:
      tags:
      - tracks
      summary: Open a track for a device in a building with a camera profile
      operationId: openTrack
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrackCreate'
        required: true
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrackOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict, or a request with this Idempotency-Key is running
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
  /v1/tracks/{track_id}/epochs:
    post:
      tags:
      - tracks
      summary: Apply an ordered batch of lamp observations, IMU samples or step events
      description: '`sequence` must be the track''s last plus one (409 `stale-sequence` otherwise, also
        when another replica applied that number first). The answer is the filtered state at the batch''s
        last stamp and what became of each measurement.'
      operationId: postEpoch
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{32}$
          title: Track Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/EpochIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EpochOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The epoch's sequence number is not the next
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/tracks/{track_id}/epochs:frames:
    post:
      tags:
      - tracks
      summary: Apply an epoch whose lamp observations come from camera frames
      description: 'Multipart: `epoch` (the JSON of `/epochs` plus `frames`, one entry per `frame` part:
        its time stamp and orientation) and the `frame` images. Each frame runs the frame path of `/v1/locate/frame`;
        the lamps it identifies enter the filter as observations at the frame''s time, and a frame without
        one is reported as a `frame` measurement with the problem''s slug as its reason.'
      operationId: postFrameEpoch
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{32}$
          title: Track Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EpochOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: The epoch's sequence number is not the next
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required:
              - epoch
              - frame
              properties:
                epoch:
                  type: string
                  description: 'FramedEpochIn as JSON: the epoch, with one `frames` entry per frame part'
                frame:
                  type: array
                  items:
                    type: string
                    format: binary
                    contentMediaType: application/octet-stream
                  description: 'The epoch''s frames in the order of `frames`: JPEG, PNG or WebP'
              additionalProperties: false
  /v1/tracks/{track_id}:
    get:
      tags:
      - tracks
      summary: The track's state and its trajectory, filtered and smoothed
      operationId: getTrack
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{32}$
          title: Track Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrackDetail'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    delete:
      tags:
      - tracks
      summary: Delete the track and everything stored of it
      operationId: deleteTrack
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{32}$
          title: Track Id
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/floor-plans:
    get:
      tags:
      - floor plans
      summary: The building's floor plans, one per level that has one (lowest ordinal first)
      operationId: listFloorPlans
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FloorPlanPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/levels/{ordinal}/floor-plan:
    get:
      tags:
      - floor plans
      summary: 'The level''s floor plan: image size and type, control points and their fit'
      operationId: getFloorPlan
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FloorPlanOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    delete:
      tags:
      - floor plans
      summary: Remove the level's floor plan (image and placement)
      operationId: deleteFloorPlan
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/levels/{ordinal}/floor-plan/image:
    put:
      tags:
      - floor plans
      summary: Store the level's floor-plan image (PNG, JPEG or WebP)
      description: Creates the floor plan (201) or replaces its image (200, If-Match required); a new
        image drops the control points, which named the old one's pixels.
      operationId: putFloorPlanImage
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FloorPlanOut'
        '201':
          description: 'Created: the level had no plan.'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FloorPlanOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          image/png:
            schema:
              type: string
              format: binary
          image/jpeg:
            schema:
              type: string
              format: binary
          image/webp:
            schema:
              type: string
              format: binary
    get:
      tags:
      - floor plans
      summary: The level's floor-plan image, as uploaded
      operationId: getFloorPlanImage
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      responses:
        '200':
          description: Successful Response
          content:
            image/png:
              schema:
                type: string
                format: binary
            image/jpeg:
              schema:
                type: string
                format: binary
            image/webp:
              schema:
                type: string
                format: binary
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/levels/{ordinal}/floor-plan/placement:
    put:
      tags:
      - floor plans
      summary: Place the image on the level by two or more control points
      description: '`similarity` (rotation, one scale, shift; two points or more) or `affine` (three points
        or more, not on one line), fitted by least squares; the answer''s `fit` gives the pixel-to-metres
        matrix and each point''s residual. If-Match required.'
      operationId: putFloorPlanPlacement
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: ordinal
        in: path
        required: true
        schema:
          type: integer
          title: Ordinal
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PlacementIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FloorPlanOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '428':
          description: If-Match is required
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/buildings/{building_id}/reports:
    post:
      tags:
      - evaluation reports
      summary: Publish an evaluation report (onelamp eval's report.json and its results)
      description: Stores `report` (report.json as written) and `results` (results.jsonl's lines; only
        each frame's truth and estimates are kept) for the building's console. The body is held to `max_report_bytes`,
        and a building keeps at most `max_reports_per_building` reports (409 past it).
      operationId: publishReport
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: Idempotency-Key
        in: header
        required: false
        description: 'Makes a retried POST safe: the first answer is stored and replayed (Idempotent-Replayed:
          true) for the same key and request; the same key with another request is 422.'
        schema:
          type: string
          minLength: 1
          maxLength: 255
          pattern: ^[ -~]+$
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/EvalReportIn'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EvalReportSummary'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
    get:
      tags:
      - evaluation reports
      summary: The building's published evaluation reports, newest first
      operationId: listReports
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EvalReportSummaryPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/reports/{report_id}:
    get:
      tags:
      - evaluation reports
      summary: 'One published report: its summary, report.json and the results'
      operationId: getReport
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: report_id
        in: path
        required: true
        schema:
          type: string
          title: Report Id
      responses:
        '200':
          description: The report, as published.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EvalReportOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    delete:
      tags:
      - evaluation reports
      summary: Delete a published report
      operationId: deleteReport
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: report_id
        in: path
        required: true
        schema:
          type: string
          title: Report Id
      responses:
        '204':
          description: Successful Response
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/ping:
    get:
      tags:
      - locate
      summary: 'Check a locate key: authentication and rate limit, no work'
      operationId: ping
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Pong'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
      security:
      - APIKeyHeader:
        - locate
  /v1/buildings/{building_id}/privacy:
    get:
      tags:
      - privacy
      summary: 'The building''s privacy settings: fix log, its retention, raw frames'
      operationId: getPrivacy
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-None-Match
        in: header
        required: false
        description: 'ETags (or *): answered 304 without a body when one matches.'
        schema:
          type: string
          maxLength: 1000
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PrivacyOut'
          headers:
            ETag: *id002
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '304':
          description: 'Not modified: If-None-Match matched the ETag'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
    put:
      tags:
      - privacy
      summary: Opt the building in or out of the fix log; allow raw frames to be stored
      description: '`If-Match` is optional here (the settings are replaced whole); when given it must
        match. Every worker applies the change on its next request.'
      operationId: putPrivacy
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: If-Match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Match
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PrivacyIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PrivacyOut'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '412':
          description: The resource changed (If-Match)
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '400':
          description: The body could not be parsed
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request body too large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported media type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/buildings/{building_id}/fixes:
    get:
      tags:
      - privacy
      summary: The building's fix log, newest first, within its retention
      operationId: listFixes
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: device_id
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9._:-]{1,64}$
          - type: 'null'
          title: Device Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 10000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/FixPage'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/buildings/{building_id}/fixes/{request_id}/frame:
    get:
      tags:
      - privacy
      summary: The frame kept with a logged frame fix (store_raw_frames)
      operationId: getFixFrame
      security:
      - APIKeyHeader:
        - survey
      parameters:
      - name: building_id
        in: path
        required: true
        schema:
          type: string
          title: Building Id
      - name: request_id
        in: path
        required: true
        schema:
          type: string
          maxLength: 64
          title: Request Id
      responses:
        '200':
          description: The uploaded frame, as it was sent
          content:
            image/jpeg: {}
            image/png: {}
            image/webp: {}
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /v1/devices/{device_id}/fixes:
    delete:
      tags:
      - privacy
      summary: Erase one device's fix history and tracks in every building
      description: The device is the `X-Device-ID` an app sent with its locate requests and the `device_id`
        it opened tracks with. Answers how many fix log rows (`deleted`) and tracks (`tracks_deleted`)
        were deleted (0 when there were none).
      operationId: eraseDevice
      security:
      - APIKeyHeader:
        - locate
      parameters:
      - name: device_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._:-]{1,64}$
          title: Device Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/DeviceErased'
        '401':
          description: Missing or invalid API key
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '403':
          description: The API key lacks the required scope
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Invalid request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '429':
          description: The key's rate limit for this scope, or the client address's failed authentications,
            are used up
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
        '503':
          description: The database or the worker's CPU pool is unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
          headers:
            Retry-After: *id001
  /metrics:
    get:
      tags:
      - health
      summary: Prometheus metrics of every worker
      operationId: metrics
      responses:
        '200':
          description: Successful Response
          content:
            text/plain:
              schema:
                type: string
        '429':
          description: Too many requests
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
components:
  schemas:
    Accuracy:
      properties:
        horizontal_m:
          type: number
          title: Horizontal M
        confidence:
          type: number
          title: Confidence
          default: 0.95
      type: object
      required:
      - horizontal_m
      title: Accuracy
    AccuracyOut:
      properties:
        horizontal_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Horizontal M
        vertical_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Vertical M
        confidence:
          type: number
          title: Confidence
          default: 0.95
      type: object
      required:
      - horizontal_m
      title: AccuracyOut
    AuditOut:
      properties:
        created_at:
          type: string
          format: date-time
          title: Created At
        key_id:
          type: string
          title: Key Id
        key_name:
          type: string
          title: Key Name
        method:
          type: string
          title: Method
        route:
          type: string
          title: Route
        path:
          type: string
          title: Path
        building_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Building Id
        resource_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Resource Id
        status:
          type: integer
          title: Status
        request_id:
          type: string
          title: Request Id
      type: object
      required:
      - created_at
      - key_id
      - key_name
      - method
      - route
      - path
      - building_id
      - resource_id
      - status
      - request_id
      title: AuditOut
      description: One admin or survey write (docs/api.md#audit-log).
    AuditPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/AuditOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: AuditPage
    BarometerIn:
      properties:
        t:
          type: number
          maximum: 1000000000.0
          minimum: -1000000000.0
          title: T
        pressure_pa:
          type: number
          maximum: 120000.0
          exclusiveMinimum: 30000.0
          title: Pressure Pa
        sigma_pa:
          type: number
          maximum: 1000.0
          exclusiveMinimum: 0.0
          title: Sigma Pa
          default: 1.5
      additionalProperties: false
      type: object
      required:
      - t
      - pressure_pa
      title: BarometerIn
      description: A static pressure reading; its noise (one sigma) defaults to a phone barometer's.
    Beacon:
      properties:
        offset_m:
          $ref: '#/components/schemas/Offset2'
        diameter_m:
          type: number
          maximum: 1.0
          exclusiveMinimum: 0.0
          title: Diameter M
      additionalProperties: false
      type: object
      required:
      - offset_m
      - diameter_m
      title: Beacon
    BuildingCreate:
      properties:
        building_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Building Id
        name:
          type: string
          maxLength: 200
          minLength: 1
          title: Name
        georeference:
          anyOf:
          - $ref: '#/components/schemas/Georeference'
          - type: 'null'
      additionalProperties: false
      type: object
      required:
      - building_id
      - name
      title: BuildingCreate
    BuildingOut:
      properties:
        building_id:
          type: string
          title: Building Id
        name:
          type: string
          title: Name
        georeference:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Georeference
        lamp_db_version:
          type: string
          title: Lamp Db Version
        version:
          type: integer
          title: Version
        created_at:
          type: string
          format: date-time
          title: Created At
        updated_at:
          type: string
          format: date-time
          title: Updated At
      type: object
      required:
      - building_id
      - name
      - georeference
      - lamp_db_version
      - version
      - created_at
      - updated_at
      title: BuildingOut
    BuildingPatch:
      properties:
        name:
          anyOf:
          - type: string
            maxLength: 200
            minLength: 1
          - type: 'null'
          title: Name
        georeference:
          anyOf:
          - $ref: '#/components/schemas/Georeference'
          - type: 'null'
      additionalProperties: false
      type: object
      title: BuildingPatch
    CalibrationCreate:
      properties:
        building_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Building Id
        lamp_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Lamp Id
        camera_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Camera Id
        references:
          items:
            anyOf:
            - $ref: '#/components/schemas/ReferenceFeatures'
            - $ref: '#/components/schemas/ReferenceById'
          type: array
          maxItems: 3
          minItems: 3
          title: References
      additionalProperties: false
      type: object
      required:
      - building_id
      - lamp_id
      - camera_id
      - references
      title: CalibrationCreate
    CalibrationOut:
      properties:
        calibration_id:
          type: string
          title: Calibration Id
        building_id:
          type: string
          title: Building Id
        lamp_id:
          type: string
          title: Lamp Id
        camera_id:
          type: string
          title: Camera Id
        optical_center_px:
          items:
            type: number
          type: array
          title: Optical Center Px
        k:
          items:
            type: number
          type: array
          title: K
        b:
          items:
            type: number
          type: array
          title: B
        vertical_distance_m:
          type: number
          title: Vertical Distance M
        residuals:
          additionalProperties: true
          type: object
          title: Residuals
        principal_point_offset_px:
          items:
            type: number
          type: array
          title: Principal Point Offset Px
        effective_focal_px:
          type: number
          title: Effective Focal Px
        created_at:
          type: string
          format: date-time
          title: Created At
      type: object
      required:
      - calibration_id
      - building_id
      - lamp_id
      - camera_id
      - optical_center_px
      - k
      - b
      - vertical_distance_m
      - residuals
      - principal_point_offset_px
      - effective_focal_px
      - created_at
      title: CalibrationOut
    CalibrationView:
      properties:
        index:
          type: integer
          title: Index
        filename:
          anyOf:
          - type: string
          - type: 'null'
          title: Filename
        found:
          type: boolean
          title: Found
        corners:
          type: integer
          title: Corners
          default: 0
        rms_px:
          anyOf:
          - type: number
          - type: 'null'
          title: Rms Px
        tilt_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Tilt Deg
        tilt_direction_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Tilt Direction Deg
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
      type: object
      required:
      - index
      - found
      title: CalibrationView
    CameraCreate:
      properties:
        width:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Width
        height:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Height
        fx:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fx
        fy:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fy
        cx:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cx
        cy:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cy
        distortion:
          items:
            type: number
            maximum: 1000.0
            minimum: -1000.0
          type: array
          maxItems: 14
          title: Distortion
        row_time_s:
          anyOf:
          - type: number
            maximum: 1.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Row Time S
        exposure_s:
          anyOf:
          - type: number
            maximum: 10.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Exposure S
        rolling_axis:
          type: string
          enum:
          - rows
          - columns
          title: Rolling Axis
          default: rows
        photodiode:
          anyOf:
          - $ref: '#/components/schemas/Photodiode'
          - type: 'null'
        camera_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Camera Id
      additionalProperties: false
      type: object
      required:
      - width
      - height
      - fx
      - fy
      - cx
      - cy
      - camera_id
      title: CameraCreate
    CameraOut:
      properties:
        camera_id:
          type: string
          title: Camera Id
        width:
          type: integer
          title: Width
        height:
          type: integer
          title: Height
        fx:
          type: number
          title: Fx
        fy:
          type: number
          title: Fy
        cx:
          type: number
          title: Cx
        cy:
          type: number
          title: Cy
        distortion:
          items:
            type: number
          type: array
          title: Distortion
        row_time_s:
          anyOf:
          - type: number
          - type: 'null'
          title: Row Time S
        exposure_s:
          anyOf:
          - type: number
          - type: 'null'
          title: Exposure S
        rolling_axis:
          type: string
          title: Rolling Axis
        photodiode:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Photodiode
        version:
          type: integer
          title: Version
        updated_at:
          type: string
          format: date-time
          title: Updated At
      type: object
      required:
      - camera_id
      - width
      - height
      - fx
      - fy
      - cx
      - cy
      - distortion
      - row_time_s
      - exposure_s
      - rolling_axis
      - photodiode
      - version
      - updated_at
      title: CameraOut
    CameraPut:
      properties:
        width:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Width
        height:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Height
        fx:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fx
        fy:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fy
        cx:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cx
        cy:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cy
        distortion:
          items:
            type: number
            maximum: 1000.0
            minimum: -1000.0
          type: array
          maxItems: 14
          title: Distortion
        row_time_s:
          anyOf:
          - type: number
            maximum: 1.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Row Time S
        exposure_s:
          anyOf:
          - type: number
            maximum: 10.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Exposure S
        rolling_axis:
          type: string
          enum:
          - rows
          - columns
          title: Rolling Axis
          default: rows
        photodiode:
          anyOf:
          - $ref: '#/components/schemas/Photodiode'
          - type: 'null'
        camera_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Camera Id
      additionalProperties: false
      type: object
      required:
      - width
      - height
      - fx
      - fy
      - cx
      - cy
      title: CameraPut
    ControlPoint:
      properties:
        local:
          $ref: '#/components/schemas/Point3'
        wgs84:
          $ref: '#/components/schemas/GeodeticPoint'
      additionalProperties: false
      type: object
      required:
      - local
      - wgs84
      title: ControlPoint
    ControlPointResidual:
      properties:
        local:
          additionalProperties:
            type: number
          type: object
          title: Local
        wgs84:
          $ref: '#/components/schemas/GeoOut'
        residual_m:
          additionalProperties:
            type: number
          type: object
          title: Residual M
        error_m:
          type: number
          title: Error M
      type: object
      required:
      - local
      - wgs84
      - residual_m
      - error_m
      title: ControlPointResidual
    Covariance:
      properties:
        order:
          items:
            type: string
          type: array
          title: Order
        matrix:
          items:
            items:
              type: number
            type: array
          type: array
          title: Matrix
      type: object
      required:
      - order
      - matrix
      title: Covariance
    CovarianceOut:
      properties:
        order:
          items:
            type: string
          type: array
          title: Order
        matrix:
          items:
            items:
              type: number
            type: array
          type: array
          title: Matrix
      type: object
      required:
      - matrix
      title: CovarianceOut
    DeviceErased:
      properties:
        device_id:
          type: string
          title: Device Id
        deleted:
          type: integer
          title: Deleted
        tracks_deleted:
          type: integer
          title: Tracks Deleted
          default: 0
      type: object
      required:
      - device_id
      - deleted
      title: DeviceErased
    ElectricalRss:
      properties:
        form:
          type: string
          const: electrical
          title: Form
        c:
          type: number
          maximum: 1000000000000.0
          exclusiveMinimum: 0.0
          title: C
        lambertian_order:
          type: number
          maximum: 1000.0
          exclusiveMinimum: 0.0
          title: Lambertian Order
        sigma_rel:
          anyOf:
          - type: number
            maximum: 10.0
            minimum: 0.0
          - type: 'null'
          title: Sigma Rel
      additionalProperties: false
      type: object
      required:
      - form
      - c
      - lambertian_order
      title: ElectricalRss
      description: 'Hou et al. eq. 6: ``P = c cos^{2m} phi cos^2 psi / d^4``.'
    EllipseIn:
      properties:
        center_px:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Center Px
        major_px:
          type: number
          maximum: 100000.0
          minimum: 0.5
          title: Major Px
        minor_px:
          type: number
          maximum: 100000.0
          minimum: 0.5
          title: Minor Px
        angle_deg:
          type: number
          maximum: 360.0
          minimum: -360.0
          title: Angle Deg
          default: 0.0
      additionalProperties: false
      type: object
      required:
      - center_px
      - major_px
      - minor_px
      title: EllipseIn
    EpochIn:
      properties:
        sequence:
          type: integer
          maximum: 2147483647.0
          minimum: 1.0
          title: Sequence
        observations:
          items:
            $ref: '#/components/schemas/TrackObservation'
          type: array
          maxItems: 64
          title: Observations
        imu:
          anyOf:
          - $ref: '#/components/schemas/ImuSamples'
          - type: 'null'
        steps:
          items:
            $ref: '#/components/schemas/StepIn'
          type: array
          maxItems: 64
          title: Steps
        barometer:
          items:
            $ref: '#/components/schemas/BarometerIn'
          type: array
          maxItems: 64
          title: Barometer
      additionalProperties: false
      type: object
      required:
      - sequence
      title: EpochIn
      description: One ordered batch; ``sequence`` is the previous epoch's plus one.
    EpochOut:
      properties:
        track_id:
          type: string
          title: Track Id
        sequence:
          type: integer
          title: Sequence
        state:
          anyOf:
          - $ref: '#/components/schemas/TrackState'
          - type: 'null'
        measurements:
          items:
            $ref: '#/components/schemas/MeasurementOut'
          type: array
          title: Measurements
      type: object
      required:
      - track_id
      - sequence
      - state
      - measurements
      title: EpochOut
    ErrorStats:
      properties:
        median:
          type: number
          title: Median
        p90:
          type: number
          title: P90
        rms:
          type: number
          title: Rms
        max:
          type: number
          title: Max
      type: object
      required:
      - median
      - p90
      - rms
      - max
      title: ErrorStats
    EstimateIn:
      properties:
        algorithm:
          type: string
          maxLength: 200
          minLength: 1
          title: Algorithm
        position:
          anyOf:
          - items:
              anyOf:
              - type: number
                maximum: 100000.0
                minimum: -100000.0
              - type: 'null'
            type: array
            maxItems: 3
            minItems: 2
          - type: 'null'
          title: Position
        radius_m:
          anyOf:
          - type: number
            maximum: 1000000.0
            minimum: 0.0
          - type: 'null'
          title: Radius M
        error_h_m:
          anyOf:
          - type: number
            maximum: 1000000.0
            minimum: 0.0
          - type: 'null'
          title: Error H M
        error_3d_m:
          anyOf:
          - type: number
            maximum: 1000000.0
            minimum: 0.0
          - type: 'null'
          title: Error 3D M
      type: object
      required:
      - algorithm
      title: EstimateIn
    EstimateOut:
      properties:
        algorithm:
          type: string
          title: Algorithm
        mode:
          type: string
          title: Mode
        lamp_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Lamp Id
        lamp_ids:
          items:
            type: string
          type: array
          title: Lamp Ids
        position:
          $ref: '#/components/schemas/PositionOut'
        accuracy:
          $ref: '#/components/schemas/AccuracyOut'
        covariance:
          anyOf:
          - $ref: '#/components/schemas/CovarianceOut'
          - type: 'null'
        heading_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Heading Deg
        orientation:
          anyOf:
          - additionalProperties:
              items:
                type: number
              type: array
            type: object
          - type: 'null'
          title: Orientation
        inputs_used:
          items:
            type: string
          type: array
          title: Inputs Used
        quality_flags:
          items:
            type: string
          type: array
          title: Quality Flags
      type: object
      required:
      - algorithm
      - mode
      - position
      - accuracy
      title: EstimateOut
    EulerDeg:
      properties:
        yaw:
          type: number
          maximum: 720.0
          minimum: -720.0
          title: Yaw
        pitch:
          type: number
          maximum: 720.0
          minimum: -720.0
          title: Pitch
        roll:
          type: number
          maximum: 720.0
          minimum: -720.0
          title: Roll
      additionalProperties: false
      type: object
      required:
      - yaw
      - pitch
      - roll
      title: EulerDeg
    EvalReportIn:
      properties:
        name:
          anyOf:
          - type: string
            maxLength: 200
            minLength: 1
          - type: 'null'
          title: Name
        report:
          $ref: '#/components/schemas/ReportBody'
        results:
          items:
            $ref: '#/components/schemas/ResultIn'
          type: array
          maxItems: 200000
          title: Results
      additionalProperties: false
      type: object
      required:
      - report
      title: EvalReportIn
    EvalReportOut:
      properties:
        report_id:
          type: string
          title: Report Id
        building_id:
          type: string
          title: Building Id
        name:
          type: string
          title: Name
        dataset:
          anyOf:
          - type: string
          - type: 'null'
          title: Dataset
        modes:
          items:
            type: string
          type: array
          title: Modes
        algorithms:
          items:
            type: string
          type: array
          title: Algorithms
        row_count:
          type: integer
          title: Row Count
        result_count:
          type: integer
          title: Result Count
        bytes:
          type: integer
          title: Bytes
        created_at:
          type: string
          format: date-time
          title: Created At
        report:
          additionalProperties: true
          type: object
          title: Report
        results:
          items:
            additionalProperties: true
            type: object
          type: array
          title: Results
      type: object
      required:
      - report_id
      - building_id
      - name
      - dataset
      - modes
      - algorithms
      - row_count
      - result_count
      - bytes
      - created_at
      - report
      - results
      title: EvalReportOut
    EvalReportSummary:
      properties:
        report_id:
          type: string
          title: Report Id
        building_id:
          type: string
          title: Building Id
        name:
          type: string
          title: Name
        dataset:
          anyOf:
          - type: string
          - type: 'null'
          title: Dataset
        modes:
          items:
            type: string
          type: array
          title: Modes
        algorithms:
          items:
            type: string
          type: array
          title: Algorithms
        row_count:
          type: integer
          title: Row Count
        result_count:
          type: integer
          title: Result Count
        bytes:
          type: integer
          title: Bytes
        created_at:
          type: string
          format: date-time
          title: Created At
      type: object
      required:
      - report_id
      - building_id
      - name
      - dataset
      - modes
      - algorithms
      - row_count
      - result_count
      - bytes
      - created_at
      title: EvalReportSummary
    FailedEstimate:
      properties:
        algorithm:
          type: string
          title: Algorithm
        lamp_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Lamp Id
        reason:
          type: string
          title: Reason
      type: object
      required:
      - algorithm
      - reason
      title: FailedEstimate
    FixGeoOut:
      properties:
        lat:
          type: number
          title: Lat
        lon:
          type: number
          title: Lon
        alt:
          type: number
          title: Alt
      type: object
      required:
      - lat
      - lon
      - alt
      title: FixGeoOut
      description: 'A fix (or a converted point) in WGS84, at the precision of a position (1e-9 degrees,

        0.1 mm).'
    FixOut:
      properties:
        request_id:
          type: string
          title: Request Id
        created_at:
          type: string
          format: date-time
          title: Created At
        device_hash:
          anyOf:
          - type: string
          - type: 'null'
          title: Device Hash
        key_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Key Id
        path:
          type: string
          title: Path
        outcome:
          type: string
          title: Outcome
        algorithm:
          anyOf:
          - type: string
          - type: 'null'
          title: Algorithm
        inputs:
          additionalProperties: true
          type: object
          title: Inputs
        result:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Result
        lamp_db_version:
          anyOf:
          - type: string
          - type: 'null'
          title: Lamp Db Version
        frame_stored:
          type: boolean
          title: Frame Stored
          default: false
      type: object
      required:
      - request_id
      - created_at
      - device_hash
      - key_id
      - path
      - outcome
      - algorithm
      - inputs
      - result
      - lamp_db_version
      title: FixOut
    FixPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/FixOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: FixPage
    FloorPlanControlPoint:
      properties:
        pixel:
          items:
            type: number
            maximum: 1000000.0
            minimum: -1000000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Pixel
        position:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Position
      additionalProperties: false
      type: object
      required:
      - pixel
      - position
      title: FloorPlanControlPoint
      description: 'One point seen on the image (pixel ``u`` right, ``v`` down, from its top-left corner)

        and where it is in the building (metres, x east, y north: docs/conventions.md#world-frame).'
    FloorPlanControlPointOut:
      properties:
        pixel:
          items:
            type: number
          type: array
          title: Pixel
        position:
          items:
            type: number
          type: array
          title: Position
      type: object
      required:
      - pixel
      - position
      title: FloorPlanControlPointOut
      description: A stored control point, as :class:`FloorPlanControlPoint` was given.
    FloorPlanOut:
      properties:
        building_id:
          type: string
          title: Building Id
        level:
          type: integer
          title: Level
        media_type:
          type: string
          title: Media Type
        width_px:
          type: integer
          title: Width Px
        height_px:
          type: integer
          title: Height Px
        bytes:
          type: integer
          title: Bytes
        sha256:
          type: string
          title: Sha256
        control_points:
          items:
            $ref: '#/components/schemas/FloorPlanControlPointOut'
          type: array
          title: Control Points
        fit:
          anyOf:
          - $ref: '#/components/schemas/PlacementFit'
          - type: 'null'
        updated_at:
          type: string
          format: date-time
          title: Updated At
      type: object
      required:
      - building_id
      - level
      - media_type
      - width_px
      - height_px
      - bytes
      - sha256
      - control_points
      - fit
      - updated_at
      title: FloorPlanOut
    GeoOut:
      properties:
        lat:
          type: number
          title: Lat
        lon:
          type: number
          title: Lon
        alt:
          type: number
          title: Alt
      type: object
      required:
      - lat
      - lon
      - alt
      title: GeoOut
      description: 'WGS84: degrees, and metres above the WGS84 ellipsoid (through the building''s

        georeference).'
    GeodeticPoint:
      properties:
        lat:
          type: number
          maximum: 90.0
          minimum: -90.0
          title: Lat
        lon:
          type: number
          maximum: 180.0
          minimum: -180.0
          title: Lon
        alt:
          type: number
          maximum: 100000.0
          minimum: -10000.0
          title: Alt
          default: 0.0
      additionalProperties: false
      type: object
      required:
      - lat
      - lon
      title: GeodeticPoint
      description: WGS84 latitude and longitude (degrees) and height above the ellipsoid (metres).
    Georeference:
      properties:
        origin_lat:
          type: number
          maximum: 90.0
          minimum: -90.0
          title: Origin Lat
        origin_lon:
          type: number
          maximum: 180.0
          minimum: -180.0
          title: Origin Lon
        origin_alt_m:
          type: number
          maximum: 100000.0
          minimum: -10000.0
          title: Origin Alt M
          default: 0.0
        rotation_deg:
          type: number
          maximum: 360.0
          minimum: -360.0
          title: Rotation Deg
          default: 0.0
      additionalProperties: false
      type: object
      required:
      - origin_lat
      - origin_lon
      title: Georeference
    GeoreferenceOut:
      properties:
        building_id:
          type: string
          title: Building Id
        georeference:
          additionalProperties: true
          type: object
          title: Georeference
        method:
          type: string
          enum:
          - origin
          - control-points
          title: Method
        control_points:
          anyOf:
          - items:
              $ref: '#/components/schemas/ControlPointResidual'
            type: array
          - type: 'null'
          title: Control Points
        rms_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Rms M
        max_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Max M
        version:
          type: integer
          title: Version
        lamp_db_version:
          type: string
          title: Lamp Db Version
      type: object
      required:
      - building_id
      - georeference
      - method
      - version
      - lamp_db_version
      title: GeoreferenceOut
    GeoreferenceSet:
      properties:
        origin_lat:
          anyOf:
          - type: number
            maximum: 90.0
            minimum: -90.0
          - type: 'null'
          title: Origin Lat
        origin_lon:
          anyOf:
          - type: number
            maximum: 180.0
            minimum: -180.0
          - type: 'null'
          title: Origin Lon
        origin_alt_m:
          type: number
          maximum: 100000.0
          minimum: -10000.0
          title: Origin Alt M
          default: 0.0
        rotation_deg:
          type: number
          maximum: 360.0
          minimum: -360.0
          title: Rotation Deg
          default: 0.0
        control_points:
          anyOf:
          - items:
              $ref: '#/components/schemas/ControlPoint'
            type: array
            maxItems: 100
            minItems: 3
          - type: 'null'
          title: Control Points
        fit_scale:
          type: boolean
          title: Fit Scale
          default: true
      additionalProperties: false
      type: object
      title: GeoreferenceSet
      description: 'Either an origin and rotation, or control points to fit them from.


        ``rotation_deg`` is the compass bearing of the building''s ``+y`` axis, clockwise from true

        north; ``origin_alt_m`` is the height of the building''s ``(0, 0, 0)`` above the WGS84

        ellipsoid. With ``control_points`` (at least three, local ``x, y, z`` and WGS84), origin,

        rotation and (unless ``fit_scale`` is false) scale are fitted by least squares in the

        local East-North-Up tangent plane, and the residuals reported.'
    GeoreferenceTest:
      properties:
        local:
          items:
            $ref: '#/components/schemas/Point3'
          type: array
          maxItems: 1000
          title: Local
        wgs84:
          items:
            $ref: '#/components/schemas/GeodeticPoint'
          type: array
          maxItems: 1000
          title: Wgs84
        georeference:
          anyOf:
          - $ref: '#/components/schemas/GeoreferenceSet'
          - type: 'null'
      additionalProperties: false
      type: object
      title: GeoreferenceTest
      description: 'Points to convert with the building''s georeference (or a candidate ``georeference``,

        not stored): ``local`` to WGS84 and back, ``wgs84`` to local and back.'
    GeoreferenceTestOut:
      properties:
        georeference:
          additionalProperties: true
          type: object
          title: Georeference
        local_to_wgs84:
          items:
            $ref: '#/components/schemas/LocalToWgs84'
          type: array
          title: Local To Wgs84
        wgs84_to_local:
          items:
            $ref: '#/components/schemas/Wgs84ToLocal'
          type: array
          title: Wgs84 To Local
        max_round_trip_m:
          type: number
          title: Max Round Trip M
      type: object
      required:
      - georeference
      - local_to_wgs84
      - wgs84_to_local
      - max_round_trip_m
      title: GeoreferenceTestOut
    ImportReport:
      properties:
        created:
          type: integer
          title: Created
        updated:
          type: integer
          title: Updated
        rows:
          items:
            $ref: '#/components/schemas/ImportRow'
          type: array
          title: Rows
        lamp_db_version:
          type: string
          title: Lamp Db Version
      type: object
      required:
      - created
      - updated
      - rows
      - lamp_db_version
      title: ImportReport
    ImportRow:
      properties:
        row:
          type: integer
          title: Row
        lamp_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Lamp Id
        status:
          type: string
          enum:
          - created
          - updated
          - ok
          - error
          title: Status
        errors:
          items:
            additionalProperties: true
            type: object
          type: array
          title: Errors
      type: object
      required:
      - row
      - lamp_id
      - status
      title: ImportRow
    ImuSamples:
      properties:
        t:
          items:
            type: number
            maximum: 1000000000.0
            minimum: -1000000000.0
          type: array
          maxItems: 4000
          minItems: 1
          title: T
        accel:
          items:
            items:
              type: number
              maximum: 10000.0
              minimum: -10000.0
            type: array
            maxItems: 3
            minItems: 3
          type: array
          maxItems: 4000
          minItems: 1
          title: Accel
        gyro:
          items:
            items:
              type: number
              maximum: 10000.0
              minimum: -10000.0
            type: array
            maxItems: 3
            minItems: 3
          type: array
          maxItems: 4000
          minItems: 1
          title: Gyro
      additionalProperties: false
      type: object
      required:
      - t
      - accel
      - gyro
      title: ImuSamples
      description: 'Raw samples in device axes: times (s), accelerometer (m/s^2, specific force) and

        gyroscope (rad/s), one row per sample, times strictly increasing.'
    InlineCamera:
      properties:
        width:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Width
        height:
          type: integer
          maximum: 100000.0
          exclusiveMinimum: 0.0
          title: Height
        fx:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fx
        fy:
          type: number
          maximum: 1000000.0
          minimum: 1.0
          title: Fy
        cx:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cx
        cy:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Cy
        distortion:
          items:
            type: number
            maximum: 1000.0
            minimum: -1000.0
          type: array
          maxItems: 14
          title: Distortion
        row_time_s:
          anyOf:
          - type: number
            maximum: 1.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Row Time S
        exposure_s:
          anyOf:
          - type: number
            maximum: 10.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Exposure S
        rolling_axis:
          type: string
          enum:
          - rows
          - columns
          title: Rolling Axis
          default: rows
        photodiode:
          anyOf:
          - $ref: '#/components/schemas/Photodiode'
          - type: 'null'
        camera_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Camera Id
      additionalProperties: false
      type: object
      required:
      - width
      - height
      - fx
      - fy
      - cx
      - cy
      title: InlineCamera
    IntrinsicsOut:
      properties:
        camera_id:
          type: string
          title: Camera Id
        width:
          type: integer
          title: Width
        height:
          type: integer
          title: Height
        fx:
          type: number
          title: Fx
        fy:
          type: number
          title: Fy
        cx:
          type: number
          title: Cx
        cy:
          type: number
          title: Cy
        distortion:
          items:
            type: number
          type: array
          title: Distortion
        reprojection_error_px:
          type: number
          title: Reprojection Error Px
        stddev_px:
          additionalProperties:
            type: number
          type: object
          title: Stddev Px
        views_used:
          type: integer
          title: Views Used
        views:
          items:
            $ref: '#/components/schemas/CalibrationView'
          type: array
          title: Views
        coverage:
          type: number
          title: Coverage
        max_tilt_deg:
          type: number
          title: Max Tilt Deg
        tilt_direction_spread_deg:
          type: number
          title: Tilt Direction Spread Deg
        previous:
          additionalProperties: true
          type: object
          title: Previous
        applied:
          type: boolean
          title: Applied
        version:
          type: integer
          title: Version
        calibrated_at:
          type: string
          format: date-time
          title: Calibrated At
      type: object
      required:
      - camera_id
      - width
      - height
      - fx
      - fy
      - cx
      - cy
      - distortion
      - reprojection_error_px
      - stddev_px
      - views_used
      - views
      - coverage
      - max_tilt_deg
      - tilt_direction_spread_deg
      - previous
      - applied
      - version
      - calibrated_at
      title: IntrinsicsOut
    ItfModulation:
      properties:
        scheme:
          type: string
          const: itf
          title: Scheme
        code:
          type: string
          title: Code
        unit_hz:
          type: number
          maximum: 10000000.0
          exclusiveMinimum: 0.0
          title: Unit Hz
          default: 20000.0
        wide_ratio:
          type: integer
          maximum: 5.0
          minimum: 2.0
          title: Wide Ratio
          default: 3
        quiet_units:
          type: integer
          maximum: 1000.0
          minimum: 1.0
          title: Quiet Units
          default: 10
      additionalProperties: false
      type: object
      required:
      - scheme
      - code
      title: ItfModulation
    ItfSignal:
      properties:
        scheme:
          type: string
          const: itf
          title: Scheme
        code:
          type: string
          title: Code
      additionalProperties: false
      type: object
      required:
      - scheme
      - code
      title: ItfSignal
    KeyCreate:
      properties:
        name:
          type: string
          maxLength: 200
          minLength: 1
          title: Name
        scopes:
          items:
            type: string
            enum:
            - locate
            - survey
            - admin
          type: array
          maxItems: 3
          minItems: 1
          title: Scopes
        buildings:
          anyOf:
          - items:
              type: string
              pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
            type: array
            maxItems: 100
            minItems: 1
          - type: 'null'
          title: Buildings
          description: 'The building ids the key may touch (docs/api.md#building-scoped-keys); absent
            or null: every building. Not allowed with the admin scope, which always reaches every building.'
      additionalProperties: false
      type: object
      required:
      - name
      - scopes
      title: KeyCreate
    KeyCreated:
      properties:
        key_id:
          type: string
          title: Key Id
        name:
          type: string
          title: Name
        scopes:
          items:
            type: string
          type: array
          title: Scopes
        buildings:
          anyOf:
          - items:
              type: string
            type: array
          - type: 'null'
          title: Buildings
        created_at:
          type: string
          format: date-time
          title: Created At
        revoked_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Revoked At
        secret:
          type: string
          title: Secret
      type: object
      required:
      - key_id
      - name
      - scopes
      - created_at
      - revoked_at
      - secret
      title: KeyCreated
    KeyOut:
      properties:
        key_id:
          type: string
          title: Key Id
        name:
          type: string
          title: Name
        scopes:
          items:
            type: string
          type: array
          title: Scopes
        buildings:
          anyOf:
          - items:
              type: string
            type: array
          - type: 'null'
          title: Buildings
        created_at:
          type: string
          format: date-time
          title: Created At
        revoked_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Revoked At
      type: object
      required:
      - key_id
      - name
      - scopes
      - created_at
      - revoked_at
      title: KeyOut
    LampAlgorithms:
      properties:
        lamp_id:
          type: string
          title: Lamp Id
        available:
          items:
            type: string
          type: array
          title: Available
        missing:
          additionalProperties:
            items:
              type: string
            type: array
          type: object
          title: Missing
      type: object
      required:
      - lamp_id
      - available
      - missing
      title: LampAlgorithms
    LampCandidate:
      properties:
        lamp_id:
          type: string
          title: Lamp Id
        log_likelihood_below_best:
          type: number
          title: Log Likelihood Below Best
      type: object
      required:
      - lamp_id
      - log_likelihood_below_best
      title: LampCandidate
    LampCreate:
      properties:
        level:
          type: integer
          maximum: 200.0
          minimum: -50.0
          title: Level
        position:
          $ref: '#/components/schemas/Point3'
        diameter_m:
          anyOf:
          - type: number
            maximum: 20.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Diameter M
        normal:
          anyOf:
          - items:
              type: number
              maximum: 1000.0
              minimum: -1000.0
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Normal
        lambertian_order:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Lambertian Order
        half_power_semi_angle_deg:
          anyOf:
          - type: number
            exclusiveMaximum: 90.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Half Power Semi Angle Deg
        optical_power_w:
          anyOf:
          - type: number
            maximum: 100000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Optical Power W
        modulation:
          oneOf:
          - $ref: '#/components/schemas/PwmModulation'
          - $ref: '#/components/schemas/ItfModulation'
          title: Modulation
          discriminator:
            propertyName: scheme
            mapping:
              itf: '#/components/schemas/ItfModulation'
              pwm: '#/components/schemas/PwmModulation'
        beacon:
          anyOf:
          - $ref: '#/components/schemas/Beacon'
          - type: 'null'
        rss_model:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/ElectricalRss'
            - $ref: '#/components/schemas/OpticalRss'
            discriminator:
              propertyName: form
              mapping:
                electrical: '#/components/schemas/ElectricalRss'
                optical: '#/components/schemas/OpticalRss'
          - type: 'null'
          title: Rss Model
        survey:
          anyOf:
          - $ref: '#/components/schemas/Survey'
          - type: 'null'
        lamp_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Lamp Id
      additionalProperties: false
      type: object
      required:
      - level
      - position
      - modulation
      - lamp_id
      title: LampCreate
    LampOut:
      properties:
        building_id:
          type: string
          title: Building Id
        lamp_id:
          type: string
          title: Lamp Id
        level:
          type: integer
          title: Level
        position:
          additionalProperties:
            type: number
          type: object
          title: Position
        diameter_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Diameter M
        normal:
          items:
            type: number
          type: array
          title: Normal
        lambertian_order:
          anyOf:
          - type: number
          - type: 'null'
          title: Lambertian Order
        half_power_semi_angle_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Half Power Semi Angle Deg
        optical_power_w:
          anyOf:
          - type: number
          - type: 'null'
          title: Optical Power W
        modulation:
          additionalProperties: true
          type: object
          title: Modulation
        beacon:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Beacon
        rss_model:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Rss Model
        survey:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Survey
        version:
          type: integer
          title: Version
        updated_at:
          type: string
          format: date-time
          title: Updated At
      type: object
      required:
      - building_id
      - lamp_id
      - level
      - position
      - diameter_m
      - normal
      - lambertian_order
      - half_power_semi_angle_deg
      - optical_power_w
      - modulation
      - beacon
      - rss_model
      - survey
      - version
      - updated_at
      title: LampOut
    LampPatch:
      properties:
        level:
          anyOf:
          - type: integer
            maximum: 200.0
            minimum: -50.0
          - type: 'null'
          title: Level
        position:
          anyOf:
          - $ref: '#/components/schemas/Point3'
          - type: 'null'
        diameter_m:
          anyOf:
          - type: number
            maximum: 20.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Diameter M
        normal:
          anyOf:
          - items:
              type: number
              maximum: 1000.0
              minimum: -1000.0
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Normal
        lambertian_order:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Lambertian Order
        half_power_semi_angle_deg:
          anyOf:
          - type: number
            exclusiveMaximum: 90.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Half Power Semi Angle Deg
        optical_power_w:
          anyOf:
          - type: number
            maximum: 100000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Optical Power W
        modulation:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/PwmModulation'
            - $ref: '#/components/schemas/ItfModulation'
            discriminator:
              propertyName: scheme
              mapping:
                itf: '#/components/schemas/ItfModulation'
                pwm: '#/components/schemas/PwmModulation'
          - type: 'null'
          title: Modulation
        beacon:
          anyOf:
          - $ref: '#/components/schemas/Beacon'
          - type: 'null'
        rss_model:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/ElectricalRss'
            - $ref: '#/components/schemas/OpticalRss'
            discriminator:
              propertyName: form
              mapping:
                electrical: '#/components/schemas/ElectricalRss'
                optical: '#/components/schemas/OpticalRss'
          - type: 'null'
          title: Rss Model
        survey:
          anyOf:
          - $ref: '#/components/schemas/Survey'
          - type: 'null'
      additionalProperties: false
      type: object
      title: LampPatch
    LampPut:
      properties:
        level:
          type: integer
          maximum: 200.0
          minimum: -50.0
          title: Level
        position:
          $ref: '#/components/schemas/Point3'
        diameter_m:
          anyOf:
          - type: number
            maximum: 20.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Diameter M
        normal:
          anyOf:
          - items:
              type: number
              maximum: 1000.0
              minimum: -1000.0
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Normal
        lambertian_order:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Lambertian Order
        half_power_semi_angle_deg:
          anyOf:
          - type: number
            exclusiveMaximum: 90.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Half Power Semi Angle Deg
        optical_power_w:
          anyOf:
          - type: number
            maximum: 100000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Optical Power W
        modulation:
          oneOf:
          - $ref: '#/components/schemas/PwmModulation'
          - $ref: '#/components/schemas/ItfModulation'
          title: Modulation
          discriminator:
            propertyName: scheme
            mapping:
              itf: '#/components/schemas/ItfModulation'
              pwm: '#/components/schemas/PwmModulation'
        beacon:
          anyOf:
          - $ref: '#/components/schemas/Beacon'
          - type: 'null'
        rss_model:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/ElectricalRss'
            - $ref: '#/components/schemas/OpticalRss'
            discriminator:
              propertyName: form
              mapping:
                electrical: '#/components/schemas/ElectricalRss'
                optical: '#/components/schemas/OpticalRss'
          - type: 'null'
          title: Rss Model
        survey:
          anyOf:
          - $ref: '#/components/schemas/Survey'
          - type: 'null'
        lamp_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Lamp Id
      additionalProperties: false
      type: object
      required:
      - level
      - position
      - modulation
      title: LampPut
    LampUsed:
      properties:
        lamp_id:
          type: string
          title: Lamp Id
        center_px:
          items:
            type: number
          type: array
          title: Center Px
        decode_score:
          anyOf:
          - type: number
          - type: 'null'
          title: Decode Score
        decode_margin:
          anyOf:
          - type: number
          - type: 'null'
          title: Decode Margin
      type: object
      required:
      - lamp_id
      - center_px
      title: LampUsed
    Level:
      properties:
        ordinal:
          type: integer
          title: Ordinal
        short_name:
          anyOf:
          - type: string
          - type: 'null'
          title: Short Name
      type: object
      required:
      - ordinal
      title: Level
    LevelCreate:
      properties:
        ordinal:
          type: integer
          maximum: 200.0
          minimum: -50.0
          title: Ordinal
        short_name:
          type: string
          maxLength: 32
          minLength: 1
          title: Short Name
        elevation_m:
          type: number
          maximum: 10000.0
          minimum: -1000.0
          title: Elevation M
          default: 0.0
      additionalProperties: false
      type: object
      required:
      - ordinal
      - short_name
      title: LevelCreate
    LevelOut:
      properties:
        building_id:
          type: string
          title: Building Id
        ordinal:
          type: integer
          title: Ordinal
        short_name:
          type: string
          title: Short Name
        elevation_m:
          type: number
          title: Elevation M
        version:
          type: integer
          title: Version
      type: object
      required:
      - building_id
      - ordinal
      - short_name
      - elevation_m
      - version
      title: LevelOut
    LevelPatch:
      properties:
        short_name:
          anyOf:
          - type: string
            maxLength: 32
            minLength: 1
          - type: 'null'
          title: Short Name
        elevation_m:
          anyOf:
          - type: number
            maximum: 10000.0
            minimum: -1000.0
          - type: 'null'
          title: Elevation M
      additionalProperties: false
      type: object
      title: LevelPatch
    LevelRef:
      properties:
        ordinal:
          type: integer
          title: Ordinal
        short_name:
          type: string
          title: Short Name
      type: object
      required:
      - ordinal
      - short_name
      title: LevelRef
    LocalToWgs84:
      properties:
        local:
          additionalProperties:
            type: number
          type: object
          title: Local
        wgs84:
          $ref: '#/components/schemas/FixGeoOut'
        round_trip_m:
          type: number
          title: Round Trip M
      type: object
      required:
      - local
      - wgs84
      - round_trip_m
      title: LocalToWgs84
    LocateOptions:
      properties:
        scale_with_height:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Scale With Height
        imu_derotation:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Imu Derotation
      additionalProperties: false
      type: object
      title: LocateOptions
    LocateRequest:
      properties:
        building_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Building Id
        camera_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Camera Id
        camera:
          anyOf:
          - $ref: '#/components/schemas/InlineCamera'
          - type: 'null'
        orientation:
          anyOf:
          - $ref: '#/components/schemas/Orientation'
          - type: 'null'
        receiver_height_m:
          anyOf:
          - type: number
            maximum: 10000.0
            minimum: -1000.0
          - type: 'null'
          title: Receiver Height M
        algorithm:
          type: string
          enum:
          - auto
          - all
          - beacon-linear
          - ellipse-pinhole
          - rss-aoa
          - conic-pose
          - fused-range
          - multi-lamp
          title: Algorithm
          default: auto
        mode:
          type: string
          enum:
          - paper
          - best
          title: Mode
          default: best
        options:
          anyOf:
          - $ref: '#/components/schemas/LocateOptions'
          - type: 'null'
        sigmas:
          anyOf:
          - $ref: '#/components/schemas/Sigmas'
          - type: 'null'
        level:
          anyOf:
          - type: integer
            maximum: 200.0
            minimum: -50.0
          - type: 'null'
          title: Level
        observations:
          items:
            $ref: '#/components/schemas/ObservationIn'
          type: array
          maxItems: 64
          minItems: 1
          title: Observations
      additionalProperties: false
      type: object
      required:
      - building_id
      - observations
      title: LocateRequest
    LocateResponse:
      properties:
        position:
          $ref: '#/components/schemas/PositionOut'
        geo:
          anyOf:
          - $ref: '#/components/schemas/FixGeoOut'
          - type: 'null'
        level:
          anyOf:
          - $ref: '#/components/schemas/LevelRef'
          - type: 'null'
        heading_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Heading Deg
        bearing_deg:
          anyOf:
          - type: number
          - type: 'null'
          title: Bearing Deg
        orientation:
          anyOf:
          - additionalProperties:
              items:
                type: number
              type: array
            type: object
          - type: 'null'
          title: Orientation
        accuracy:
          $ref: '#/components/schemas/AccuracyOut'
        covariance:
          anyOf:
          - $ref: '#/components/schemas/CovarianceOut'
          - type: 'null'
        algorithm:
          type: string
          title: Algorithm
        mode:
          type: string
          title: Mode
        estimates:
          items:
            $ref: '#/components/schemas/EstimateOut'
          type: array
          title: Estimates
        failed:
          items:
            $ref: '#/components/schemas/FailedEstimate'
          type: array
          title: Failed
        lamps:
          items:
            $ref: '#/components/schemas/LampUsed'
          type: array
          title: Lamps
        features:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Features
        unidentified:
          items:
            $ref: '#/components/schemas/UnidentifiedLamp'
          type: array
          title: Unidentified
        quality_flags:
          items:
            type: string
          type: array
          title: Quality Flags
        timing_ms:
          additionalProperties:
            type: number
          type: object
          title: Timing Ms
        lamp_db_version:
          type: string
          title: Lamp Db Version
        request_id:
          type: string
          title: Request Id
      type: object
      required:
      - position
      - level
      - heading_deg
      - accuracy
      - covariance
      - algorithm
      - mode
      - lamps
      - timing_ms
      - lamp_db_version
      - request_id
      title: LocateResponse
    MeasurementOut:
      properties:
        kind:
          type: string
          enum:
          - lamp
          - heading
          - step
          - barometer
          - frame
          title: Kind
        t:
          type: number
          title: T
        used:
          type: boolean
          title: Used
        lamp_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Lamp Id
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        mahalanobis_d2:
          anyOf:
          - type: number
          - type: 'null'
          title: Mahalanobis D2
        gate_d2:
          anyOf:
          - type: number
          - type: 'null'
          title: Gate D2
      type: object
      required:
      - kind
      - t
      - used
      title: MeasurementOut
    ObservationIn:
      properties:
        lamp_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Lamp Id
        signal:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/PwmSignal'
            - $ref: '#/components/schemas/ItfSignal'
            discriminator:
              propertyName: scheme
              mapping:
                itf: '#/components/schemas/ItfSignal'
                pwm: '#/components/schemas/PwmSignal'
          - type: 'null'
          title: Signal
        center_px:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Center Px
        ellipse:
          anyOf:
          - $ref: '#/components/schemas/EllipseIn'
          - type: 'null'
        beacon_px:
          anyOf:
          - items:
              type: number
              maximum: 100000.0
              minimum: -100000.0
            type: array
            maxItems: 2
            minItems: 2
          - type: 'null'
          title: Beacon Px
        rss:
          anyOf:
          - type: number
            maximum: 1000000000000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Rss
        decode_score:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Decode Score
        center_sigma_px:
          anyOf:
          - type: number
            maximum: 10000.0
            exclusiveMinimum: 0.0
            description: This centre's own one-sigma, pixels, when it is less certain than sigmas.pixel_px
              (a lamp cut by the frame's edge); the larger of the two is used.
          - type: 'null'
          title: Center Sigma Px
      additionalProperties: false
      type: object
      required:
      - center_px
      title: ObservationIn
    Offset2:
      properties:
        x:
          type: number
          maximum: 10.0
          minimum: -10.0
          title: X
        y:
          type: number
          maximum: 10.0
          minimum: -10.0
          title: Y
      additionalProperties: false
      type: object
      required:
      - x
      - y
      title: Offset2
    OpticalRss:
      properties:
        form:
          type: string
          const: optical
          title: Form
        a:
          type: number
          maximum: 1000000000000.0
          exclusiveMinimum: 0.0
          title: A
        lambertian_order:
          type: number
          maximum: 1000.0
          exclusiveMinimum: 0.0
          title: Lambertian Order
        receiver_exponent:
          type: number
          maximum: 1000.0
          exclusiveMinimum: 0.0
          title: Receiver Exponent
          default: 1.0
        sigma_rel:
          anyOf:
          - type: number
            maximum: 10.0
            minimum: 0.0
          - type: 'null'
          title: Sigma Rel
      additionalProperties: false
      type: object
      required:
      - form
      - a
      - lambertian_order
      title: OpticalRss
      description: '``RSS = a (m + 1) cos^m phi cos^M psi / d^2``.'
    Orientation:
      properties:
        quaternion:
          anyOf:
          - items:
              type: number
              maximum: 1.001
              minimum: -1.001
            type: array
            maxItems: 4
            minItems: 4
          - type: 'null'
          title: Quaternion
        euler_deg:
          anyOf:
          - $ref: '#/components/schemas/EulerDeg'
          - type: 'null'
      additionalProperties: false
      type: object
      title: Orientation
      description: '``R_wc`` as a unit quaternion ``[w, x, y, z]`` or Euler angles

        (docs/conventions.md#orientation).'
    BuildingPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/BuildingOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: BuildingPage
    CalibrationPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/CalibrationOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: CalibrationPage
    CameraPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/CameraOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: CameraPage
    EvalReportSummaryPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/EvalReportSummary'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: EvalReportSummaryPage
    FloorPlanPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/FloorPlanOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: FloorPlanPage
    KeyPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/KeyOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: KeyPage
    LampPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/LampOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: LampPage
    LevelPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/LevelOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: LevelPage
    ReferencePage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/ReferenceOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
      type: object
      required:
      - items
      - total
      title: ReferencePage
    Photodiode:
      properties:
        offset_m:
          anyOf:
          - $ref: '#/components/schemas/PhotodiodeOffset'
          - type: 'null'
        d1_m:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: D1 M
        d2_m:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: D2 M
        omega1_deg:
          anyOf:
          - type: number
            maximum: 360.0
            minimum: -360.0
          - type: 'null'
          title: Omega1 Deg
        omega2_deg:
          anyOf:
          - type: number
            maximum: 360.0
            minimum: -360.0
          - type: 'null'
          title: Omega2 Deg
        normal:
          anyOf:
          - items:
              type: number
              maximum: 1000.0
              minimum: -1000.0
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Normal
      additionalProperties: false
      type: object
      title: Photodiode
      description: 'Where the photodiode sits relative to the camera.


        Either ``offset_m`` in the camera frame, or Hou et al.''s eq. 15 description: the camera at

        ``d1_m`` and the photodiode at ``d2_m`` from the receiver centre, at angles ``omega1_deg`` and

        ``omega2_deg`` from the receiver''s axis (taken as the camera''s +x, in the sensor plane).

        ``normal`` is the photodiode''s normal in the camera frame (default: the optical axis).'
    PhotodiodeOffset:
      properties:
        x:
          type: number
          maximum: 1.0
          minimum: -1.0
          title: X
        y:
          type: number
          maximum: 1.0
          minimum: -1.0
          title: Y
        z:
          type: number
          maximum: 1.0
          minimum: -1.0
          title: Z
      additionalProperties: false
      type: object
      required:
      - x
      - y
      - z
      title: PhotodiodeOffset
    PlacementFit:
      properties:
        model:
          type: string
          enum:
          - similarity
          - affine
          title: Model
        matrix:
          items:
            items:
              type: number
            type: array
          type: array
          title: Matrix
        scale_m_per_px:
          items:
            type: number
          type: array
          title: Scale M Per Px
        rotation_deg:
          type: number
          title: Rotation Deg
        residuals_m:
          items:
            type: number
          type: array
          title: Residuals M
        rms_m:
          type: number
          title: Rms M
        redundancy:
          type: integer
          title: Redundancy
      type: object
      required:
      - model
      - matrix
      - scale_m_per_px
      - rotation_deg
      - residuals_m
      - rms_m
      - redundancy
      title: PlacementFit
    PlacementIn:
      properties:
        control_points:
          items:
            $ref: '#/components/schemas/FloorPlanControlPoint'
          type: array
          maxItems: 32
          minItems: 2
          title: Control Points
        model:
          type: string
          enum:
          - similarity
          - affine
          title: Model
          default: similarity
      additionalProperties: false
      type: object
      required:
      - control_points
      title: PlacementIn
    Point3:
      properties:
        x:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: X
        y:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Y
        z:
          type: number
          maximum: 100000.0
          minimum: -100000.0
          title: Z
      additionalProperties: false
      type: object
      required:
      - x
      - y
      - z
      title: Point3
    Pong:
      properties:
        status:
          type: string
          title: Status
        key_id:
          type: string
          title: Key Id
        scopes:
          items:
            type: string
          type: array
          title: Scopes
        cpu_pools:
          additionalProperties:
            type: integer
          type: object
          title: Cpu Pools
      type: object
      required:
      - status
      - key_id
      - scopes
      title: Pong
    Position:
      properties:
        x:
          type: number
          title: X
        y:
          type: number
          title: Y
        z:
          type: number
          title: Z
        frame:
          type: string
          title: Frame
        unit:
          type: string
          const: m
          title: Unit
          default: m
      type: object
      required:
      - x
      - y
      - z
      - frame
      title: Position
    PositionOut:
      properties:
        x:
          type: number
          title: X
        y:
          type: number
          title: Y
        z:
          type: number
          title: Z
        frame:
          type: string
          title: Frame
        unit:
          type: string
          const: m
          title: Unit
          default: m
      type: object
      required:
      - x
      - y
      - z
      - frame
      title: PositionOut
    PrivacyIn:
      properties:
        fix_log_enabled:
          type: boolean
          title: Fix Log Enabled
        fix_log_retention_days:
          anyOf:
          - type: integer
            maximum: 3650.0
            minimum: 1.0
          - type: 'null'
          title: Fix Log Retention Days
        store_raw_frames:
          type: boolean
          title: Store Raw Frames
          default: false
      additionalProperties: false
      type: object
      required:
      - fix_log_enabled
      title: PrivacyIn
    PrivacyOut:
      properties:
        building_id:
          type: string
          title: Building Id
        fix_log_enabled:
          type: boolean
          title: Fix Log Enabled
        fix_log_retention_days:
          type: integer
          title: Fix Log Retention Days
        store_raw_frames:
          type: boolean
          title: Store Raw Frames
      type: object
      required:
      - building_id
      - fix_log_enabled
      - fix_log_retention_days
      - store_raw_frames
      title: PrivacyOut
    PwmModulation:
      properties:
        scheme:
          type: string
          const: pwm
          title: Scheme
        frequency_hz:
          type: number
          maximum: 1000000.0
          exclusiveMinimum: 0.0
          title: Frequency Hz
        duty:
          type: number
          exclusiveMaximum: 1.0
          exclusiveMinimum: 0.0
          title: Duty
      additionalProperties: false
      type: object
      required:
      - scheme
      - frequency_hz
      - duty
      title: PwmModulation
    PwmSignal:
      properties:
        scheme:
          type: string
          const: pwm
          title: Scheme
        frequency_hz:
          type: number
          maximum: 1000000.0
          exclusiveMinimum: 0.0
          title: Frequency Hz
        duty:
          anyOf:
          - type: number
            exclusiveMaximum: 1.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Duty
      additionalProperties: false
      type: object
      required:
      - scheme
      - frequency_hz
      title: PwmSignal
    ReceiverTilt:
      properties:
        angle_deg:
          type: number
          maximum: 180.0
          minimum: 0.0
          title: Angle Deg
        azimuth_deg:
          type: number
          maximum: 360.0
          minimum: -360.0
          title: Azimuth Deg
          default: 0.0
      additionalProperties: false
      type: object
      required:
      - angle_deg
      title: ReceiverTilt
      description: 'The photodiode normal leans ``angle_deg`` from straight up, towards the building

        azimuth ``azimuth_deg`` (counter-clockwise from ``+x``): normal

        ``(sin a cos az, sin a sin az, cos a)``.'
    ReferenceById:
      properties:
        reference_id:
          type: string
          maxLength: 40
          minLength: 1
          title: Reference Id
      additionalProperties: false
      type: object
      required:
      - reference_id
      title: ReferenceById
    ReferenceFeatures:
      properties:
        receiver_position:
          $ref: '#/components/schemas/Point3'
        center_px:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Center Px
        beacon_px:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Beacon Px
      additionalProperties: false
      type: object
      required:
      - receiver_position
      - center_px
      - beacon_px
      title: ReferenceFeatures
    ReferenceOut:
      properties:
        reference_id:
          type: string
          title: Reference Id
        building_id:
          type: string
          title: Building Id
        lamp_id:
          type: string
          title: Lamp Id
        camera_id:
          type: string
          title: Camera Id
        receiver_position:
          additionalProperties:
            type: number
          type: object
          title: Receiver Position
        center_px:
          items:
            type: number
          type: array
          title: Center Px
        beacon_px:
          items:
            type: number
          type: array
          title: Beacon Px
        rotated_from:
          anyOf:
          - type: string
          - type: 'null'
          title: Rotated From
        created_at:
          type: string
          format: date-time
          title: Created At
      type: object
      required:
      - reference_id
      - building_id
      - lamp_id
      - camera_id
      - receiver_position
      - center_px
      - beacon_px
      - rotated_from
      - created_at
      title: ReferenceOut
    ReportBody:
      properties:
        meta:
          additionalProperties: true
          type: object
          title: Meta
        rows:
          items:
            additionalProperties: true
            type: object
          type: array
          maxItems: 10000
          title: Rows
      additionalProperties: true
      type: object
      required:
      - rows
      title: ReportBody
      description: '``report.json``: its ``rows`` (one per algorithm, mode and condition group) and

        ``meta`` are checked; the rest is the evaluator''s and kept as sent.'
    ResultIn:
      properties:
        frame_id:
          type: string
          maxLength: 200
          minLength: 1
          title: Frame Id
        mode:
          type: string
          maxLength: 200
          minLength: 1
          title: Mode
        algorithm:
          type: string
          maxLength: 200
          minLength: 1
          title: Algorithm
        path:
          type: string
          maxLength: 32
          title: Path
          default: ''
        truth:
          items:
            anyOf:
            - type: number
              maximum: 100000.0
              minimum: -100000.0
            - type: 'null'
          type: array
          maxItems: 3
          minItems: 2
          title: Truth
        estimates:
          items:
            $ref: '#/components/schemas/EstimateIn'
          type: array
          maxItems: 64
          title: Estimates
      type: object
      required:
      - frame_id
      - mode
      - algorithm
      - truth
      title: ResultIn
      description: 'One line of ``results.jsonl``: a frame''s truth and each algorithm''s estimate (other

        fields of the line are dropped).'
    RowTimeFrame:
      properties:
        index:
          type: integer
          title: Index
        filename:
          anyOf:
          - type: string
          - type: 'null'
          title: Filename
        width:
          type: integer
          title: Width
        height:
          type: integer
          title: Height
        turned:
          type: boolean
          title: Turned
        lamps_found:
          type: integer
          title: Lamps Found
        lamps_decoded:
          type: integer
          title: Lamps Decoded
        lamps_used:
          type: integer
          title: Lamps Used
        median_ratio:
          anyOf:
          - type: number
          - type: 'null'
          title: Median Ratio
      type: object
      required:
      - index
      - width
      - height
      - turned
      - lamps_found
      - lamps_decoded
      - lamps_used
      title: RowTimeFrame
    RowTimeLamp:
      properties:
        frame:
          type: integer
          title: Frame
        center_px:
          items:
            type: number
          type: array
          title: Center Px
        decode_score:
          type: number
          title: Decode Score
        measured_frequency_hz:
          anyOf:
          - type: number
          - type: 'null'
          title: Measured Frequency Hz
        registered_frequency_hz:
          anyOf:
          - type: number
          - type: 'null'
          title: Registered Frequency Hz
        ratio:
          anyOf:
          - type: number
          - type: 'null'
          title: Ratio
        row_time_s:
          anyOf:
          - type: number
          - type: 'null'
          title: Row Time S
        periods:
          anyOf:
          - type: number
          - type: 'null'
          title: Periods
        span_rows:
          anyOf:
          - type: number
          - type: 'null'
          title: Span Rows
        weight:
          type: number
          title: Weight
          default: 0.0
        used:
          type: boolean
          title: Used
          default: false
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
      type: object
      required:
      - frame
      - center_px
      - decode_score
      title: RowTimeLamp
      description: 'One lamp of one frame: what was measured, what it was matched to, whether it counted.


        ``center_px`` is in the profile''s sensor frame (a frame stored turned by 90° is turned

        back first). ``reason`` says why an unused lamp was left out: ``no-signal`` (no PWM signal

        read), ``out-of-range`` (no registered frequency within ``max_error``), ``frame-outlier``

        (its ratio strays from its frame''s median), ``outlier`` (from all frames'' median).'
    RowTimeOut:
      properties:
        camera_id:
          type: string
          title: Camera Id
        row_time_s:
          type: number
          title: Row Time S
        standard_error_s:
          type: number
          title: Standard Error S
        relative_standard_error:
          type: number
          title: Relative Standard Error
        spread_standard_error_s:
          anyOf:
          - type: number
          - type: 'null'
          title: Spread Standard Error S
        resolution_floor_s:
          type: number
          title: Resolution Floor S
        initial_row_time_s:
          type: number
          title: Initial Row Time S
        relative_change:
          type: number
          title: Relative Change
        frequencies_hz:
          items:
            type: number
          type: array
          title: Frequencies Hz
        max_error:
          type: number
          title: Max Error
        lamps_used:
          type: integer
          title: Lamps Used
        frames_used:
          type: integer
          title: Frames Used
        lamps:
          items:
            $ref: '#/components/schemas/RowTimeLamp'
          type: array
          title: Lamps
        frames:
          items:
            $ref: '#/components/schemas/RowTimeFrame'
          type: array
          title: Frames
        previous:
          additionalProperties: true
          type: object
          title: Previous
        applied:
          type: boolean
          title: Applied
        version:
          type: integer
          title: Version
        calibrated_at:
          type: string
          format: date-time
          title: Calibrated At
      type: object
      required:
      - camera_id
      - row_time_s
      - standard_error_s
      - relative_standard_error
      - spread_standard_error_s
      - resolution_floor_s
      - initial_row_time_s
      - relative_change
      - frequencies_hz
      - max_error
      - lamps_used
      - frames_used
      - lamps
      - frames
      - previous
      - applied
      - version
      - calibrated_at
      title: RowTimeOut
    RssFitFixed:
      properties:
        lambertian_order:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Lambertian Order
        receiver_exponent:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Receiver Exponent
      additionalProperties: false
      type: object
      title: RssFitFixed
    RssFitOut:
      properties:
        building_id:
          type: string
          title: Building Id
        lamp_id:
          type: string
          title: Lamp Id
        form:
          type: string
          title: Form
        rss_model:
          additionalProperties: true
          type: object
          title: Rss Model
        parameters:
          additionalProperties:
            $ref: '#/components/schemas/RssParameter'
          type: object
          title: Parameters
        notes:
          items:
            type: string
          type: array
          title: Notes
        fit:
          $ref: '#/components/schemas/RssFitStats'
        validation:
          anyOf:
          - $ref: '#/components/schemas/RssFitStats'
          - type: 'null'
        applied:
          type: boolean
          title: Applied
        lamp_version:
          type: integer
          title: Lamp Version
        lamp_db_version:
          type: string
          title: Lamp Db Version
        fitted_at:
          type: string
          format: date-time
          title: Fitted At
      type: object
      required:
      - building_id
      - lamp_id
      - form
      - rss_model
      - parameters
      - notes
      - fit
      - validation
      - applied
      - lamp_version
      - lamp_db_version
      - fitted_at
      title: RssFitOut
    RssFitRequest:
      properties:
        form:
          type: string
          enum:
          - optical
          - electrical
          title: Form
          default: optical
        rows:
          items:
            $ref: '#/components/schemas/RssSurveyRow'
          type: array
          maxItems: 5000
          minItems: 3
          title: Rows
        validation_rows:
          items:
            $ref: '#/components/schemas/RssSurveyRow'
          type: array
          maxItems: 5000
          title: Validation Rows
        fixed:
          anyOf:
          - $ref: '#/components/schemas/RssFitFixed'
          - type: 'null'
        loss:
          type: string
          enum:
          - linear
          - soft_l1
          - huber
          - cauchy
          title: Loss
          default: soft_l1
        loss_scale:
          type: number
          maximum: 10.0
          minimum: 0.001
          title: Loss Scale
          default: 0.1
        apply:
          type: boolean
          title: Apply
          default: true
        include_rows:
          type: boolean
          title: Include Rows
          default: true
      additionalProperties: false
      type: object
      required:
      - rows
      title: RssFitRequest
      description: 'Survey rows to fit the lamp''s RSS model to, in log space

        (docs/algorithms.md#rss-model-fitting).


        ``validation_rows`` are not fitted, only evaluated (held-out error). ``fixed`` holds

        parameters at given values. ``loss`` is the robust loss on log residuals and

        ``loss_scale`` its scale (0.1: about 10 %). ``apply: false`` fits and reports without

        storing (no If-Match needed then).'
    RssFitStats:
      properties:
        rows:
          type: integer
          title: Rows
        rms_residual_log:
          type: number
          title: Rms Residual Log
        distance_error_m:
          $ref: '#/components/schemas/ErrorStats'
        relative_distance_error:
          $ref: '#/components/schemas/ErrorStats'
        per_row:
          anyOf:
          - items:
              $ref: '#/components/schemas/RssRowOut'
            type: array
          - type: 'null'
          title: Per Row
      type: object
      required:
      - rows
      - rms_residual_log
      - distance_error_m
      - relative_distance_error
      title: RssFitStats
    RssParameter:
      properties:
        value:
          type: number
          title: Value
        stderr:
          anyOf:
          - type: number
          - type: 'null'
          title: Stderr
        fixed:
          type: boolean
          title: Fixed
          default: false
      type: object
      required:
      - value
      title: RssParameter
    RssRowOut:
      properties:
        index:
          type: integer
          title: Index
        rss:
          type: number
          title: Rss
        predicted_rss:
          type: number
          title: Predicted Rss
        residual_log:
          type: number
          title: Residual Log
        distance_m:
          type: number
          title: Distance M
        distance_rss_m:
          type: number
          title: Distance Rss M
        distance_error_m:
          type: number
          title: Distance Error M
      type: object
      required:
      - index
      - rss
      - predicted_rss
      - residual_log
      - distance_m
      - distance_rss_m
      - distance_error_m
      title: RssRowOut
    RssSurveyRow:
      properties:
        position:
          $ref: '#/components/schemas/Point3'
        normal:
          anyOf:
          - items:
              type: number
              maximum: 1000.0
              minimum: -1000.0
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Normal
        tilt:
          anyOf:
          - $ref: '#/components/schemas/ReceiverTilt'
          - type: 'null'
        rss:
          type: number
          maximum: 1000000000000.0
          exclusiveMinimum: 0.0
          title: Rss
      additionalProperties: false
      type: object
      required:
      - position
      - rss
      title: RssSurveyRow
      description: 'One survey reading: photodiode position, its normal (default straight up; or a tilt),

        and the RSS in the receiver''s own linear units.'
    Sigmas:
      properties:
        pixel_px:
          anyOf:
          - type: number
            maximum: 1000.0
            minimum: 0.0
          - type: 'null'
          title: Pixel Px
        axis_px:
          anyOf:
          - type: number
            maximum: 1000.0
            minimum: 0.0
          - type: 'null'
          title: Axis Px
        tilt_deg:
          anyOf:
          - type: number
            maximum: 90.0
            minimum: 0.0
          - type: 'null'
          title: Tilt Deg
        yaw_deg:
          anyOf:
          - type: number
            maximum: 180.0
            minimum: 0.0
          - type: 'null'
          title: Yaw Deg
        rss_rel:
          anyOf:
          - type: number
            maximum: 10.0
            minimum: 0.0
          - type: 'null'
          title: Rss Rel
        receiver_height_m:
          anyOf:
          - type: number
            maximum: 100.0
            minimum: 0.0
          - type: 'null'
          title: Receiver Height M
      additionalProperties: false
      type: object
      title: Sigmas
    StepIn:
      properties:
        t:
          type: number
          maximum: 1000000000.0
          minimum: -1000000000.0
          title: T
        heading_deg:
          anyOf:
          - type: number
            maximum: 360.0
            minimum: -360.0
          - type: 'null'
          title: Heading Deg
        heading_sigma_deg:
          type: number
          maximum: 180.0
          exclusiveMinimum: 0.0
          title: Heading Sigma Deg
          default: 5.0
        length_m:
          anyOf:
          - type: number
            maximum: 3.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Length M
        length_sigma_m:
          type: number
          maximum: 3.0
          exclusiveMinimum: 0.0
          title: Length Sigma M
          default: 0.1
      additionalProperties: false
      type: object
      required:
      - t
      title: StepIn
      description: A step the phone detected itself, with its heading estimate and step length if any.
    Survey:
      properties:
        surveyed_by:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          title: Surveyed By
        surveyed_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Surveyed At
        position_sigma_m:
          anyOf:
          - type: number
            maximum: 10.0
            minimum: 0.0
          - type: 'null'
          title: Position Sigma M
      additionalProperties: false
      type: object
      title: Survey
    SurveyCheckOut:
      properties:
        building_id:
          type: string
          title: Building Id
        lamp_db_version:
          type: string
          title: Lamp Db Version
        lamps:
          type: integer
          title: Lamps
        cameras:
          items:
            type: string
          type: array
          title: Cameras
        parameters:
          additionalProperties: true
          type: object
          title: Parameters
        ok:
          type: boolean
          title: Ok
        counts:
          additionalProperties:
            type: integer
          type: object
          title: Counts
        issues:
          items:
            $ref: '#/components/schemas/SurveyIssue'
          type: array
          title: Issues
        algorithms:
          items:
            $ref: '#/components/schemas/LampAlgorithms'
          type: array
          title: Algorithms
      type: object
      required:
      - building_id
      - lamp_db_version
      - lamps
      - cameras
      - parameters
      - ok
      - counts
      - issues
      - algorithms
      title: SurveyCheckOut
    SurveyIssue:
      properties:
        kind:
          type: string
          title: Kind
          examples:
          - pwm-ambiguous
          - itf-duplicate-code
          - itf-packet-too-long
        severity:
          type: string
          enum:
          - error
          - warning
          - info
          title: Severity
        lamp_ids:
          items:
            type: string
          type: array
          title: Lamp Ids
        level:
          anyOf:
          - type: integer
          - type: 'null'
          title: Level
        detail:
          type: string
          title: Detail
        data:
          additionalProperties: true
          type: object
          title: Data
      type: object
      required:
      - kind
      - severity
      - lamp_ids
      - detail
      title: SurveyIssue
    TrackCreate:
      properties:
        building_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Building Id
        camera_id:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          title: Camera Id
        device_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9._:-]{1,64}$
          - type: 'null'
          title: Device Id
      additionalProperties: false
      type: object
      required:
      - building_id
      - camera_id
      title: TrackCreate
    TrackDetail:
      properties:
        track_id:
          type: string
          title: Track Id
        building_id:
          type: string
          title: Building Id
        camera_id:
          type: string
          title: Camera Id
        sequence:
          type: integer
          title: Sequence
        created_at:
          type: string
          format: date-time
          title: Created At
        expires_at:
          type: string
          format: date-time
          title: Expires At
        state:
          anyOf:
          - $ref: '#/components/schemas/TrackState'
          - type: 'null'
        filtered:
          items:
            $ref: '#/components/schemas/TrajectoryPoint'
          type: array
          title: Filtered
        smoothed:
          items:
            $ref: '#/components/schemas/TrajectoryPoint'
          type: array
          title: Smoothed
      type: object
      required:
      - track_id
      - building_id
      - camera_id
      - sequence
      - created_at
      - expires_at
      - state
      - filtered
      - smoothed
      title: TrackDetail
    TrackObservation:
      properties:
        lamp_id:
          anyOf:
          - type: string
            pattern: ^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$
          - type: 'null'
          title: Lamp Id
        signal:
          anyOf:
          - oneOf:
            - $ref: '#/components/schemas/PwmSignal'
            - $ref: '#/components/schemas/ItfSignal'
            discriminator:
              propertyName: scheme
              mapping:
                itf: '#/components/schemas/ItfSignal'
                pwm: '#/components/schemas/PwmSignal'
          - type: 'null'
          title: Signal
        center_px:
          items:
            type: number
            maximum: 100000.0
            minimum: -100000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Center Px
        ellipse:
          anyOf:
          - $ref: '#/components/schemas/EllipseIn'
          - type: 'null'
        beacon_px:
          anyOf:
          - items:
              type: number
              maximum: 100000.0
              minimum: -100000.0
            type: array
            maxItems: 2
            minItems: 2
          - type: 'null'
          title: Beacon Px
        rss:
          anyOf:
          - type: number
            maximum: 1000000000000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Rss
        decode_score:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Decode Score
        center_sigma_px:
          anyOf:
          - type: number
            maximum: 10000.0
            exclusiveMinimum: 0.0
            description: This centre's own one-sigma, pixels, when it is less certain than sigmas.pixel_px
              (a lamp cut by the frame's edge); the larger of the two is used.
          - type: 'null'
          title: Center Sigma Px
        t:
          type: number
          maximum: 1000000000.0
          minimum: -1000000000.0
          title: T
        orientation:
          $ref: '#/components/schemas/Orientation'
        sigmas:
          anyOf:
          - $ref: '#/components/schemas/Sigmas'
          - type: 'null'
      additionalProperties: false
      type: object
      required:
      - center_px
      - t
      - orientation
      title: TrackObservation
      description: A ``/v1/locate`` observation with its time and the IMU orientation of its frame.
    TrackOut:
      properties:
        track_id:
          type: string
          title: Track Id
        building_id:
          type: string
          title: Building Id
        camera_id:
          type: string
          title: Camera Id
        sequence:
          type: integer
          title: Sequence
        created_at:
          type: string
          format: date-time
          title: Created At
        expires_at:
          type: string
          format: date-time
          title: Expires At
        state:
          anyOf:
          - $ref: '#/components/schemas/TrackState'
          - type: 'null'
      type: object
      required:
      - track_id
      - building_id
      - camera_id
      - sequence
      - created_at
      - expires_at
      - state
      title: TrackOut
    TrackState:
      properties:
        t:
          type: number
          title: T
        position:
          $ref: '#/components/schemas/Position'
        velocity:
          additionalProperties:
            type: number
          type: object
          title: Velocity
        speed_m_s:
          type: number
          title: Speed M S
        heading_deg:
          type: number
          title: Heading Deg
        heading_sigma_deg:
          type: number
          title: Heading Sigma Deg
        level:
          anyOf:
          - $ref: '#/components/schemas/Level'
          - type: 'null'
        accuracy:
          $ref: '#/components/schemas/Accuracy'
        covariance:
          $ref: '#/components/schemas/Covariance'
        step_length_m:
          type: number
          title: Step Length M
      type: object
      required:
      - t
      - position
      - velocity
      - speed_m_s
      - heading_deg
      - heading_sigma_deg
      - level
      - accuracy
      - covariance
      - step_length_m
      title: TrackState
    TrajectoryPoint:
      properties:
        t:
          type: number
          title: T
        position:
          $ref: '#/components/schemas/Position'
        horizontal_m:
          type: number
          title: Horizontal M
      type: object
      required:
      - t
      - position
      - horizontal_m
      title: TrajectoryPoint
    UnidentifiedLamp:
      properties:
        center_px:
          items:
            type: number
          type: array
          title: Center Px
        reason:
          type: string
          title: Reason
        signal:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Signal
        decode_score:
          anyOf:
          - type: number
          - type: 'null'
          title: Decode Score
        decode_margin:
          anyOf:
          - type: number
          - type: 'null'
          title: Decode Margin
        candidates:
          items:
            $ref: '#/components/schemas/LampCandidate'
          type: array
          title: Candidates
      type: object
      required:
      - center_px
      - reason
      title: UnidentifiedLamp
      description: 'A lamp the frame shows that the fix does not use, and why: ``not-identified``,

        ``ambiguous`` (two registered signals explain the stripes about equally),

        ``stripes-unclear``, ``unregistered-signal``, ``duplicate-of:<lamp>`` (a second image of

        a lamp already used: reflection, halo), ``not-on-a-lamp`` (no plausible lamp is there

        from the solved pose), ``inconsistent-with-pose``, ``unverified`` (too few lamps for a

        pose to check it against), ``signal-shared-by-lamps``.'
    Wgs84ToLocal:
      properties:
        wgs84:
          $ref: '#/components/schemas/FixGeoOut'
        local:
          additionalProperties:
            type: number
          type: object
          title: Local
        round_trip_m:
          type: number
          title: Round Trip M
      type: object
      required:
      - wgs84
      - local
      - round_trip_m
      title: Wgs84ToLocal
    ProblemError:
      properties:
        loc:
          items:
            anyOf:
            - type: string
            - type: integer
          title: Loc
          type: array
        msg:
          title: Msg
          type: string
        type:
          title: Type
          type: string
      required:
      - msg
      - type
      title: ProblemError
      type: object
    Problem:
      additionalProperties: true
      description: RFC 9457 problem details, as every error response carries them.
      properties:
        type:
          examples:
          - /problems/validation-error
          title: Type
          type: string
        title:
          title: Title
          type: string
        status:
          title: Status
          type: integer
        detail:
          title: Detail
          type: string
        errors:
          anyOf:
          - items:
              $ref: '#/components/schemas/ProblemError'
            type: array
          - type: 'null'
          default: null
          title: Errors
        request_id:
          anyOf:
          - type: string
          - type: 'null'
          default: null
          title: Request Id
      required:
      - type
      - title
      - status
      - detail
      title: Problem
      type: object
  securitySchemes:
    APIKeyHeader:
      type: apiKey
      description: 'An API key: the bootstrap admin key or a secret from POST /v1/keys.'
      in: header
      name: X-API-Key
