-- 0003: the derivative cache becomes bounded and self-describing. A derivative names its source
-- blob and its encoder settings in columns of their own (gc no longer reads them off the
-- cache-key layout "source|map|edge|settings|pipeline"), used_at is indexed for evicting the
-- least recently used, and derive_settings holds the settings the server last started with, so
-- that derivatives made with other settings (unreachable: their keys are never asked for) can
-- be collected, by the server's gc pass or by `idmatd gc`.
ALTER TABLE derivatives ADD COLUMN source_sha256 TEXT NOT NULL DEFAULT '';
-- "settings|pipeline": what follows source, map and edge in the key.
ALTER TABLE derivatives ADD COLUMN settings TEXT NOT NULL DEFAULT '';
UPDATE derivatives SET
    source_sha256 = substr(cache_key, 1, 64),
    settings = substr(substr(substr(cache_key, 66), instr(substr(cache_key, 66), '|') + 1),
                      instr(substr(substr(cache_key, 66), instr(substr(cache_key, 66), '|') + 1),
                            '|') + 1);
CREATE INDEX derivatives_by_source ON derivatives (source_sha256);
CREATE INDEX derivatives_by_use ON derivatives (used_at);

-- The derivative settings of the running server, one row per "settings|pipeline" it makes;
-- replaced at every start. Empty (a database no server has started on since 0003): nothing is
-- collected for its settings.
CREATE TABLE derive_settings (
    settings TEXT PRIMARY KEY
) WITHOUT ROWID;
