-- 0008: leases, so that the nodes of one installation (several `idmatd serve` on one database)
-- share out work that should run once: a derivative computed once cluster-wide ("derive:KEY"),
-- the periodic gc on one node at a time ("gc"). A lease is held by one node until expires_at;
-- its holder renews it while it works and deletes it when done; a node that died leaves a row
-- that any other node takes over once it has expired. Advisory: losing a lease costs work done
-- twice, never a wrong answer (db/db_lease.h).
CREATE TABLE leases (
    name        TEXT    PRIMARY KEY,
    holder      TEXT    NOT NULL,           -- the node: "RANDOM HOST:PID", random per process
    expires_at  INTEGER NOT NULL,           -- Unix milliseconds, by the holder's clock
    acquired_at INTEGER NOT NULL            -- when this holder took it (renewals keep it)
) WITHOUT ROWID;
