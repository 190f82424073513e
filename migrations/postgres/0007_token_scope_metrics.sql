-- 0007 (PostgreSQL 15): ../0007_token_scope_metrics.sql. The metrics scope: a token that reads
-- GET /metrics and nothing else (a Prometheus scraper holds no right to any project), so it
-- names no project. PostgreSQL changes the CHECK in place (SQLite rebuilds the table).
ALTER TABLE tokens DROP CONSTRAINT tokens_scope;
ALTER TABLE tokens ADD CONSTRAINT tokens_scope
    CHECK (scope IN ('read', 'write', 'admin', 'metrics'));
ALTER TABLE tokens ADD CONSTRAINT tokens_metrics_everywhere
    CHECK (scope <> 'metrics' OR project_id IS NULL);
