-- 0003: the bytes of the documents each project stores (entity documents; the index's root
-- Extensions are counted where the cap is checked), kept up to date by triggers, so that the
-- cap on a project's total (--max-project-bytes) is checked inside the write transaction
-- without reading the project.
ALTER TABLE projects ADD COLUMN doc_bytes INTEGER NOT NULL DEFAULT 0;

UPDATE projects SET doc_bytes = (
    SELECT coalesce(sum(length(CAST(doc AS BLOB))), 0) FROM entities
    WHERE entities.project_id = projects.id);

CREATE TRIGGER entities_bytes_insert AFTER INSERT ON entities BEGIN
    UPDATE projects SET doc_bytes = doc_bytes + length(CAST(NEW.doc AS BLOB))
    WHERE id = NEW.project_id;
END;

CREATE TRIGGER entities_bytes_update AFTER UPDATE OF doc ON entities BEGIN
    UPDATE projects
    SET doc_bytes = doc_bytes - length(CAST(OLD.doc AS BLOB)) + length(CAST(NEW.doc AS BLOB))
    WHERE id = NEW.project_id;
END;

CREATE TRIGGER entities_bytes_delete AFTER DELETE ON entities BEGIN
    UPDATE projects SET doc_bytes = doc_bytes - length(CAST(OLD.doc AS BLOB))
    WHERE id = OLD.project_id;
END;
