-- 0002 (PostgreSQL 15): ../0002_secrets.sql. Server-wide secrets, made once at random and kept
-- with the data so that every node and every restart agrees on them: the key that makes ETags
-- opaque (no project id or revision can be read off one).
CREATE TABLE secrets (
    name  text  PRIMARY KEY,
    value bytea NOT NULL CHECK (octet_length(value) = 32)
);
