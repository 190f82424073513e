-- 0006: the search index of materials across projects (GET /v1/materials; db_search.h).
-- material_facts holds what a search filters on, one row per material, computed by the
-- server from the material and its metamaterial (db_search_facts_fn) in the write's own
-- transaction; material_words is the full-text side (FTS5): the material's name words and its
-- project's name and title. Materials stored before 0006 are indexed the next time a server
-- opens the database (db_open with search_facts).
CREATE TABLE material_facts (
    entity_id   INTEGER PRIMARY KEY REFERENCES entities (id) ON DELETE CASCADE,
    project_id  INTEGER NOT NULL,
    public      INTEGER NOT NULL,          -- the project's visibility, copied
    class       TEXT,                      -- NULL: no taxonomy
    mat         TEXT,
    coa         TEXT,
    rou REAL, bri REAL, con REAL, fre REAL, ref REAL,  -- resolved; NULL: not of its class
    profile     TEXT    NOT NULL,
    maps        INTEGER NOT NULL DEFAULT 0,  -- db_map_bit
    thumbnail   TEXT                       -- the DiffuseMap texture
);
-- Hits come in entity id order: each index gives a filter's hits in that order too.
CREATE INDEX material_facts_by_project ON material_facts (project_id, entity_id);
CREATE INDEX material_facts_by_class ON material_facts (class, entity_id);
CREATE INDEX material_facts_by_mat ON material_facts (mat, entity_id);

-- Names split into words by the server (camelCase, letters and digits) and by the tokenizer
-- on '_' and '-'; prefix indexes for the last word of a query typed so far. detail=none: only
-- "which rows have these words" is asked, never phrases.
CREATE VIRTUAL TABLE material_words USING fts5 (
    words, project,
    tokenize = "unicode61 remove_diacritics 2 separators '_-'",
    prefix = '2 3',
    detail = none
);
-- No trigger removes a deleted material's words (a trigger may not write a virtual table
-- under trusted_schema=OFF): db/ does it before deleting (db_search_forget).
