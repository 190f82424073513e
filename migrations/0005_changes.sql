-- 0005: the change log behind GET /v1/projects/{p}/changes (incremental sync of mirrors).
-- One row per thing a mirror holds: an entity (kind, name) or an image file of a texture
-- (kind 'image', name = the texture, file = "diffuse_std.jpg"), carrying the project revision
-- and the operation of its last change. A later change of the same thing replaces its row
-- (UNIQUE ... ON CONFLICT REPLACE), so the log is as long as the project plus its tombstones,
-- not as long as its history, and "everything after revision N" is still complete: whatever
-- changed after N has a row with a revision above N.
--
-- Triggers write it, in the transaction of the write itself, on every path that changes
-- entities or images (entity put/patch/delete, index replace, image put/delete, cascades).
-- The writers bump the project's revision before they delete, so a tombstone takes the
-- revision of its own write. Deletions ('deleted' rows, the tombstones) are pruned after
-- --tombstone-days by the gc pass (db_changes_prune); projects.changes_floor is then the
-- highest revision pruned: a client that synced before it may have missed a deletion (410).
CREATE TABLE changes (
    id          INTEGER PRIMARY KEY,
    project_id  INTEGER NOT NULL,          -- no foreign key: rows go with db_project_delete
    revision    INTEGER NOT NULL,
    kind        TEXT    NOT NULL CHECK (kind IN ('material', 'metamaterial', 'mapping',
                                                 'texture', 'image')),
    name        TEXT    NOT NULL,          -- the stored spelling at the time of the change
    file        TEXT    NOT NULL DEFAULT '',  -- images: the file name; entities: ''
    op          TEXT    NOT NULL CHECK (op IN ('created', 'replaced', 'deleted')),
    at          INTEGER NOT NULL,          -- Unix seconds of the change
    UNIQUE (project_id, kind, name COLLATE NOCASE, file)
);
CREATE INDEX changes_by_revision ON changes (project_id, revision, id);
CREATE INDEX changes_tombstones ON changes (at) WHERE op = 'deleted';

ALTER TABLE projects ADD COLUMN changes_floor INTEGER NOT NULL DEFAULT 0;

-- What exists already: one 'created' row each, at the revision of its last change.
INSERT INTO changes (project_id, revision, kind, name, op, at)
SELECT project_id, revision, kind, name, 'created', updated_at FROM entities;
INSERT INTO changes (project_id, revision, kind, name, file, op, at)
SELECT e.project_id, e.revision, 'image', e.name, i.file_name, 'created', i.created_at
FROM images i JOIN entities e ON e.id = i.entity_id;

-- (No ON CONFLICT REPLACE on the table: an UPSERT's triggers run with ABORT, whatever the
-- constraint says; so each trigger deletes the old row first.)
CREATE TRIGGER changes_entity_insert AFTER INSERT ON entities BEGIN
    DELETE FROM changes WHERE project_id = NEW.project_id AND kind = NEW.kind
        AND name = NEW.name COLLATE NOCASE AND file = '';
    INSERT INTO changes (project_id, revision, kind, name, op, at)
    VALUES (NEW.project_id, NEW.revision, NEW.kind, NEW.name, 'created', NEW.updated_at);
END;

CREATE TRIGGER changes_entity_update AFTER UPDATE OF revision ON entities
WHEN NEW.revision <> OLD.revision BEGIN
    DELETE FROM changes WHERE project_id = NEW.project_id AND kind = NEW.kind
        AND name = NEW.name COLLATE NOCASE AND file = '';
    INSERT INTO changes (project_id, revision, kind, name, op, at)
    VALUES (NEW.project_id, NEW.revision, NEW.kind, NEW.name, 'replaced', NEW.updated_at);
END;

-- Not while the project itself goes (its rows are deleted with it). A texture's images go
-- with it: their rows become tombstones of the same revision.
CREATE TRIGGER changes_entity_delete AFTER DELETE ON entities
WHEN EXISTS (SELECT 1 FROM projects WHERE id = OLD.project_id) BEGIN
    DELETE FROM changes WHERE project_id = OLD.project_id AND kind = OLD.kind
        AND name = OLD.name COLLATE NOCASE AND file = '';
    INSERT INTO changes (project_id, revision, kind, name, op, at)
    VALUES (OLD.project_id, (SELECT revision FROM projects WHERE id = OLD.project_id), OLD.kind,
            OLD.name, 'deleted', CAST(strftime('%s', 'now') AS INTEGER));
    UPDATE changes SET op = 'deleted',
        revision = (SELECT revision FROM projects WHERE id = OLD.project_id),
        at = CAST(strftime('%s', 'now') AS INTEGER)
    WHERE project_id = OLD.project_id AND kind = 'image' AND name = OLD.name COLLATE NOCASE
      AND op <> 'deleted';
END;

-- The image triggers delete the file's old row by (entity, file): the texture's project and
-- name are those of entity_id.
CREATE TRIGGER changes_image_insert AFTER INSERT ON images BEGIN
    DELETE FROM changes WHERE id IN (SELECT c.id FROM changes c JOIN entities e
        ON c.project_id = e.project_id AND c.name = e.name COLLATE NOCASE
        WHERE e.id = NEW.entity_id AND c.kind = 'image' AND c.file = NEW.file_name);
    INSERT INTO changes (project_id, revision, kind, name, file, op, at)
    SELECT e.project_id, p.revision, 'image', e.name, NEW.file_name, 'created', NEW.created_at
    FROM entities e JOIN projects p ON p.id = e.project_id WHERE e.id = NEW.entity_id;
END;

-- A replacement under another file name (diffuse_std.jpg by diffuse_std.png) is the old
-- file's deletion and the new one's creation.
CREATE TRIGGER changes_image_update AFTER UPDATE ON images BEGIN
    DELETE FROM changes WHERE id IN (SELECT c.id FROM changes c JOIN entities e
        ON c.project_id = e.project_id AND c.name = e.name COLLATE NOCASE
        WHERE e.id = NEW.entity_id AND c.kind = 'image'
          AND c.file IN (OLD.file_name, NEW.file_name));
    INSERT INTO changes (project_id, revision, kind, name, file, op, at)
    SELECT e.project_id, p.revision, 'image', e.name, OLD.file_name, 'deleted', NEW.created_at
    FROM entities e JOIN projects p ON p.id = e.project_id
    WHERE e.id = NEW.entity_id AND OLD.file_name <> NEW.file_name;
    INSERT INTO changes (project_id, revision, kind, name, file, op, at)
    SELECT e.project_id, p.revision, 'image', e.name, NEW.file_name,
           CASE WHEN OLD.file_name = NEW.file_name THEN 'replaced' ELSE 'created' END,
           NEW.created_at
    FROM entities e JOIN projects p ON p.id = e.project_id WHERE e.id = NEW.entity_id;
END;

-- While its texture still exists (a texture's own deletion writes its images' tombstones).
CREATE TRIGGER changes_image_delete AFTER DELETE ON images BEGIN
    DELETE FROM changes WHERE id IN (SELECT c.id FROM changes c JOIN entities e
        ON c.project_id = e.project_id AND c.name = e.name COLLATE NOCASE
        WHERE e.id = OLD.entity_id AND c.kind = 'image' AND c.file = OLD.file_name);
    INSERT INTO changes (project_id, revision, kind, name, file, op, at)
    SELECT e.project_id, p.revision, 'image', e.name, OLD.file_name, 'deleted',
           CAST(strftime('%s', 'now') AS INTEGER)
    FROM entities e JOIN projects p ON p.id = e.project_id WHERE e.id = OLD.entity_id;
END;
