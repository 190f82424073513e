/*
 * env_file: loads the `export NAME='value'` lines that scripts/test-s3.sh and
 * scripts/test-postgres.sh write to DIR/env into this process's environment, so that a test
 * program sees the running server exactly as a shell that ran `eval "$(script env DIR)"`.
 */
#ifndef TESTS_ENV_FILE_H
#define TESTS_ENV_FILE_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Returns the number of variables set, -1 when the file cannot be read. */
static inline int
env_file_load(const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return -1;
    }
    char line[2048];
    int n = 0;
    while (fgets(line, sizeof(line), f) != NULL) {
        char *name = line, *eq, *end;
        if (strncmp(name, "export ", 7) == 0) {
            name += 7;
        }
        if ((eq = strchr(name, '=')) == NULL) {
            continue;
        }
        *eq = '\0';
        char *value = eq + 1;
        value[strcspn(value, "\n")] = '\0';
        end = value + strlen(value);
        if (*value == '\'' && end > value + 1 && end[-1] == '\'') {
            value++;
            end[-1] = '\0';
        }
        setenv(name, value, 1);
        n++;
    }
    fclose(f);
    return n;
}

#endif
