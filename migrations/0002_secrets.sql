-- Server-wide secrets, made once at random and kept with the data so that every node and
-- every restart agrees on them: the key that makes ETags opaque (no project id or revision
-- can be read off one).
CREATE TABLE secrets (
    name  TEXT PRIMARY KEY,
    value BLOB NOT NULL CHECK (length(value) = 32)
);
