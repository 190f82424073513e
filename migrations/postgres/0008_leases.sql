-- 0008 (PostgreSQL 15): ../0008_leases.sql. Leases, so that the nodes of one installation share
-- out work that should run once: a derivative computed once cluster-wide ("derive:KEY"), the
-- periodic gc on one node at a time ("gc"). A lease is held by one node until expires_at; a node
-- that died leaves a row that any other node takes over once it has expired.
CREATE TABLE leases (
    name        text   PRIMARY KEY,
    holder      text   NOT NULL,  -- the node: "RANDOM HOST:PID", random per process
    expires_at  bigint NOT NULL,  -- Unix milliseconds, by the holder's clock
    acquired_at bigint NOT NULL   -- when this holder took it (renewals keep it)
);
