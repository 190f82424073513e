-- 0004 (PostgreSQL 15): ../0004_project_bytes.sql. The bytes of the documents each project
-- stores, kept up to date by triggers, so that the cap on a project's total
-- (--max-project-bytes) is checked inside the write transaction without reading the project.
-- SQLite's length(CAST(doc AS BLOB)) is octet_length(doc): the UTF-8 bytes (the databases
-- idmatd uses are UTF-8; scripts/test-postgres.sh makes them so).
ALTER TABLE projects ADD COLUMN doc_bytes bigint NOT NULL DEFAULT 0;

UPDATE projects SET doc_bytes = (
    SELECT coalesce(sum(octet_length(doc)), 0) FROM entities
    WHERE entities.project_id = projects.id);

-- SQLite's triggers add each change to projects.doc_bytes at once. Here that would update the
-- project's row once per entity, and PostgreSQL makes every update of a row a new version that
-- the next update of the same transaction walks to: an index replacement of n entities costs
-- O(n^2) (20,000 entities took 23 s of the server's CPU). So the triggers append each change
-- to project_bytes_delta, and the writer folds a project's deltas into doc_bytes when it reads
-- the total (db/store.c, project_bytes: once or twice a write). A project's deletion leaves
-- its deltas behind (its entities' deletions are some), which db_project_delete removes.
CREATE TABLE project_bytes_delta (
    project_id  bigint  NOT NULL,
    delta       bigint  NOT NULL
);
CREATE INDEX project_bytes_delta_by_project ON project_bytes_delta (project_id);

CREATE FUNCTION entities_bytes() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    IF TG_OP = 'INSERT' THEN
        INSERT INTO project_bytes_delta VALUES (NEW.project_id, octet_length(NEW.doc));
    ELSIF TG_OP = 'UPDATE' THEN
        INSERT INTO project_bytes_delta
        VALUES (NEW.project_id, octet_length(NEW.doc) - octet_length(OLD.doc));
    ELSE
        INSERT INTO project_bytes_delta VALUES (OLD.project_id, -octet_length(OLD.doc));
    END IF;
    RETURN NULL;
END;
$$;

CREATE TRIGGER entities_bytes_insert AFTER INSERT ON entities
    FOR EACH ROW EXECUTE FUNCTION entities_bytes();
CREATE TRIGGER entities_bytes_update AFTER UPDATE OF doc ON entities
    FOR EACH ROW EXECUTE FUNCTION entities_bytes();
CREATE TRIGGER entities_bytes_delete AFTER DELETE ON entities
    FOR EACH ROW EXECUTE FUNCTION entities_bytes();
