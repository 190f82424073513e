-- 0004 (PostgreSQL 15): ../0004_project_bytes.sql. The bytes of the documents each project
-- stores, kept up to date by triggers, so that the cap on a project's total
-- (--max-project-bytes) is checked inside the write transaction without reading the project.
-- SQLite's length(CAST(doc AS BLOB)) is octet_length(doc): the UTF-8 bytes (the databases
-- idmatd uses are UTF-8; scripts/test-postgres.sh makes them so).
ALTER TABLE projects ADD COLUMN doc_bytes bigint NOT NULL DEFAULT 0;

UPDATE projects SET doc_bytes = (
    SELECT coalesce(sum(octet_length(doc)), 0) FROM entities
    WHERE entities.project_id = projects.id);

-- SQLite's trigger bodies become one PL/pgSQL function for the three events.
CREATE FUNCTION entities_bytes() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    IF TG_OP = 'INSERT' THEN
        UPDATE projects SET doc_bytes = doc_bytes + octet_length(NEW.doc)
        WHERE id = NEW.project_id;
    ELSIF TG_OP = 'UPDATE' THEN
        UPDATE projects
        SET doc_bytes = doc_bytes - octet_length(OLD.doc) + octet_length(NEW.doc)
        WHERE id = NEW.project_id;
    ELSE
        UPDATE projects SET doc_bytes = doc_bytes - octet_length(OLD.doc)
        WHERE id = OLD.project_id;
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
