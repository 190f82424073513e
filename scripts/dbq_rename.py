#!/usr/bin/env python3
"""Renames SQLite calls in db/ (and tests that reach into db/) to the statement interface of
db/dbq.h, which runs them on SQLite or PostgreSQL. Idempotent: a converted file is unchanged.

    python3 scripts/dbq_rename.py FILE...
"""
import re
import sys

TYPES = [
    (r"\bsqlite3_stmt\b", "struct dbq"),
    (r"\bsqlite3\s*\*", "struct dbc *"),
]
CALLS = {
    "sqlite3_step": "dbq_step",
    "sqlite3_reset": "dbq_reset",
    "sqlite3_finalize": "dbq_finalize",
    "sqlite3_clear_bindings": "dbq_clear_bindings",
    "sqlite3_prepare_v2": "dbq_prepare_v2",
    "sqlite3_bind_parameter_count": "dbq_bind_parameter_count",
    "sqlite3_exec": "dbc_exec",
    "sqlite3_errmsg": "dbc_errmsg",
    "sqlite3_errcode": "dbc_errcode",
    "sqlite3_changes": "dbc_changes",
    "sqlite3_get_autocommit": "dbc_get_autocommit",
    "sqlite3_last_insert_rowid": "dbc_last_insert_rowid",
    "sqlite3_free": "dbc_free",
}


def convert(text):
    for pat, rep in TYPES:
        text = re.sub(pat, rep, text)
    text = re.sub(r"\bsqlite3_(bind|column)_(\w+)\s*\(", r"dbq_\1_\2(", text)
    for old, new in CALLS.items():
        text = re.sub(r"\b" + old + r"\s*\(", new + "(", text)
    return text


for path in sys.argv[1:]:
    with open(path) as f:
        old = f.read()
    new = convert(old)
    if new != old:
        with open(path, "w") as f:
            f.write(new)
        print("converted", path)
