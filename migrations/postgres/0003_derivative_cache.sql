-- 0003 (PostgreSQL 15): ../0003_derivative_cache.sql. A derivative names its source blob and its
-- encoder settings in columns of their own, used_at is indexed for evicting the least recently
-- used, and derive_settings holds the settings the server last started with.
ALTER TABLE derivatives ADD COLUMN source_sha256 text NOT NULL DEFAULT '';
-- "settings|pipeline": what follows source, map and edge in the key
-- ("source|map|edge|settings|pipeline"); a key with fewer fields keeps what SQLite's instr()
-- arithmetic keeps (the regular expression then does not match and removes nothing).
ALTER TABLE derivatives ADD COLUMN settings text NOT NULL DEFAULT '';
UPDATE derivatives SET
    source_sha256 = substr(cache_key, 1, 64),
    settings = regexp_replace(substr(cache_key, 66), '^[^|]*\|([^|]*\|)?', '');
CREATE INDEX derivatives_by_source ON derivatives (source_sha256);
CREATE INDEX derivatives_by_use ON derivatives (used_at);

-- The derivative settings of the running server, one row per "settings|pipeline" it makes;
-- replaced at every start.
CREATE TABLE derive_settings (
    settings text PRIMARY KEY
);
