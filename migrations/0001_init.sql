-- 0001: the core schema. Forward-only: never edit this file once released; add 0002_*.sql.
-- Times are Unix seconds (UTC). Names are ASCII (R-NAME-1), so NOCASE is exactly the
-- case-tolerant comparison of R-NAME-2.

-- AUTOINCREMENT: a project id is never reused, so (project id, revision) identifies one
-- version of anything in one project for good (ETags are made of it).
CREATE TABLE projects (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT    NOT NULL UNIQUE COLLATE NOCASE,
    title       TEXT    NOT NULL DEFAULT '',
    visibility  TEXT    NOT NULL DEFAULT 'public' CHECK (visibility IN ('public', 'private')),
    extensions  TEXT,                             -- the index's root Extensions, verbatim JSON
    revision    INTEGER NOT NULL DEFAULT 1,      -- grows with every change in the project
    created_at  INTEGER NOT NULL,
    updated_at  INTEGER NOT NULL
);

-- All four kinds in one table: the UNIQUE constraint is R-NAME-2 across kinds.
CREATE TABLE entities (
    id          INTEGER PRIMARY KEY,
    project_id  INTEGER NOT NULL REFERENCES projects (id) ON DELETE CASCADE,
    kind        TEXT    NOT NULL CHECK (kind IN ('material', 'metamaterial', 'mapping', 'texture')),
    name        TEXT    NOT NULL,
    doc         TEXT    NOT NULL,                 -- the client's document, canonical JSON
    warnings    TEXT    NOT NULL DEFAULT '[]',    -- JSON array of should-rule findings
    revision    INTEGER NOT NULL DEFAULT 1,      -- the project's revision of its last change
    created_at  INTEGER NOT NULL,
    updated_at  INTEGER NOT NULL,
    UNIQUE (project_id, name COLLATE NOCASE),
    UNIQUE (project_id, id)
);
CREATE INDEX entities_by_kind ON entities (project_id, kind, name COLLATE NOCASE);

-- A reference from one entity to another of the same project (R-ENT-2): the composite keys
-- make a reference into another project impossible. The check on the target is deferred to
-- COMMIT, so that a whole project can be replaced or deleted in one transaction, while a
-- transaction that would leave a dangling reference fails.
CREATE TABLE refs (
    project_id  INTEGER NOT NULL,
    from_id     INTEGER NOT NULL,
    role        TEXT    NOT NULL,                 -- the field: 'DiffuseMap', 'Mapping', ...
    to_id       INTEGER NOT NULL,
    PRIMARY KEY (from_id, role),
    FOREIGN KEY (project_id, from_id) REFERENCES entities (project_id, id) ON DELETE CASCADE,
    FOREIGN KEY (project_id, to_id) REFERENCES entities (project_id, id)
        DEFERRABLE INITIALLY DEFERRED
) WITHOUT ROWID;
CREATE INDEX refs_by_target ON refs (to_id);

-- Content-addressed files under <data>/blobs/ab/cd/<sha256>, shared across projects.
CREATE TABLE blobs (
    sha256      TEXT    PRIMARY KEY CHECK (length(sha256) = 64),
    bytes       INTEGER NOT NULL CHECK (bytes >= 0),
    created_at  INTEGER NOT NULL
) WITHOUT ROWID;

-- Uploaded texture images: one per (texture, map, resolution).
CREATE TABLE images (
    id          INTEGER PRIMARY KEY,
    entity_id   INTEGER NOT NULL REFERENCES entities (id) ON DELETE CASCADE,
    map         TEXT    NOT NULL,
    res         TEXT    NOT NULL CHECK (res IN ('low', 'std', 'high')),
    file_name   TEXT    NOT NULL,
    format      TEXT    NOT NULL CHECK (format IN ('jpeg', 'png', 'webp')),
    sha256      TEXT    NOT NULL REFERENCES blobs (sha256),
    bytes       INTEGER NOT NULL,
    width       INTEGER NOT NULL,
    height      INTEGER NOT NULL,
    channels    INTEGER NOT NULL,
    info        TEXT    NOT NULL DEFAULT '{}',    -- JSON: mean colour, warnings, ICC action
    created_at  INTEGER NOT NULL,
    UNIQUE (entity_id, map, res)
);
CREATE INDEX images_by_blob ON images (sha256);

-- Computed derivatives, keyed by everything that determines their bytes.
CREATE TABLE derivatives (
    cache_key   TEXT    PRIMARY KEY,
    sha256      TEXT    NOT NULL REFERENCES blobs (sha256),
    width       INTEGER NOT NULL,
    height      INTEGER NOT NULL,
    created_at  INTEGER NOT NULL,
    used_at     INTEGER NOT NULL
) WITHOUT ROWID;
CREATE INDEX derivatives_by_blob ON derivatives (sha256);

-- Bearer tokens, stored only as SHA-256 of the secret.
CREATE TABLE tokens (
    id          INTEGER PRIMARY KEY,
    hash        BLOB    NOT NULL UNIQUE CHECK (length(hash) = 32),
    label       TEXT    NOT NULL DEFAULT '',
    scope       TEXT    NOT NULL CHECK (scope IN ('read', 'write', 'admin')),
    project_id  INTEGER REFERENCES projects (id) ON DELETE CASCADE,   -- NULL: every project
    created_at  INTEGER NOT NULL,
    expires_at  INTEGER,                                            -- NULL: never
    revoked_at  INTEGER,
    last_used_at INTEGER
);
