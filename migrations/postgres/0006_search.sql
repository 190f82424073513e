-- 0006 (PostgreSQL 15): ../0006_search.sql, the search index of materials across projects
-- (GET /v1/materials). material_facts is the same table; material_words, an FTS5 table in
-- SQLite, is a plain table here with a generated tsvector column and a GIN index on it.
CREATE TABLE material_facts (
    entity_id   bigint  PRIMARY KEY REFERENCES entities (id) ON DELETE CASCADE,
    project_id  bigint  NOT NULL,
    public      bigint  NOT NULL,          -- the project's visibility, copied (0 or 1)
    class       text,                      -- NULL: no taxonomy
    mat         text,
    coa         text,
    rou double precision, bri double precision, con double precision,  -- resolved; NULL:
    fre double precision, ref double precision,                        -- not of its class
    profile     text    NOT NULL,
    maps        bigint  NOT NULL DEFAULT 0,  -- db_map_bit
    thumbnail   text                       -- the DiffuseMap texture
);
-- Hits come in entity id order: each index gives a filter's hits in that order too.
CREATE INDEX material_facts_by_project ON material_facts (project_id, entity_id);
CREATE INDEX material_facts_by_class ON material_facts (class, entity_id);
CREATE INDEX material_facts_by_mat ON material_facts (mat, entity_id);
-- A project's materials in id order, a page at a time (db/search.c, pg_reindex): without it a
-- page after an id may scan the project from its first material, and reindexing it is
-- quadratic.
CREATE INDEX entities_by_kind_id ON entities (project_id, kind, id);

-- FTS5's tokenizer "unicode61 remove_diacritics 2 separators '_-'" as a text search
-- configuration: the default parser, words lower-cased and stripped of their diacritics
-- (unaccent, a trusted extension of PostgreSQL's contrib), no stemming and no stop words
-- (the 'simple' dictionary). Punctuation becomes spaces before parsing (tsv below): unicode61
-- separates words at every character that is not a letter or a digit, where PostgreSQL's
-- parser would keep "Bois/Pierre" as one path, "Jardin-2" as "jardin" and "-2", "x@y.z" as an
-- e-mail address.
CREATE EXTENSION IF NOT EXISTS unaccent;
CREATE TEXT SEARCH CONFIGURATION idmat_words (COPY = pg_catalog.simple);
ALTER TEXT SEARCH CONFIGURATION idmat_words
    ALTER MAPPING FOR asciiword, asciihword, hword_asciipart, word, hword, hword_part
    WITH unaccent, simple;

-- One row per material (SQLite's rowid is entity_id): its name words, split by the server
-- (camelCase, letters and digits), and its project's name and title. The words go when their
-- material goes (a foreign key; in SQLite db_search_forget deletes them, since a trigger may
-- not write a virtual table under trusted_schema=OFF). strip(): positions are never asked for
-- (FTS5's detail=none). A prefix query ('oa:*') uses the GIN index as FTS5's prefix indexes
-- do, without their being declared.
CREATE TABLE material_words (
    entity_id   bigint  PRIMARY KEY REFERENCES entities (id) ON DELETE CASCADE,
    words       text    NOT NULL,
    project     text    NOT NULL,
    tsv         tsvector GENERATED ALWAYS AS (strip(to_tsvector('idmat_words',
                    regexp_replace(words || ' ' || project, '[[:punct:]]+', ' ', 'g')))) STORED
);
CREATE INDEX material_words_tsv ON material_words USING gin (tsv);
