-- The metrics scope: a token that reads GET /metrics and nothing else (a Prometheus scraper
-- holds no right to any project). SQLite cannot change a CHECK constraint in place, so the
-- table is made anew with the wider CHECK and the rows copied, ids and all.
CREATE TABLE tokens_new (
    id          INTEGER PRIMARY KEY,
    hash        BLOB    NOT NULL UNIQUE CHECK (length(hash) = 32),
    label       TEXT    NOT NULL DEFAULT '',
    scope       TEXT    NOT NULL CHECK (scope IN ('read', 'write', 'admin', 'metrics')),
    project_id  INTEGER REFERENCES projects (id) ON DELETE CASCADE,   -- NULL: every project
    created_at  INTEGER NOT NULL,
    expires_at  INTEGER,                                            -- NULL: never
    revoked_at  INTEGER,
    last_used_at INTEGER,
    CHECK (scope <> 'metrics' OR project_id IS NULL)
);
INSERT INTO tokens_new (id, hash, label, scope, project_id, created_at, expires_at, revoked_at,
                        last_used_at)
    SELECT id, hash, label, scope, project_id, created_at, expires_at, revoked_at, last_used_at
    FROM tokens;
DROP TABLE tokens;
ALTER TABLE tokens_new RENAME TO tokens;
