/* Entity names (R-NAME-1, R-NAME-2); see idm_name.h. */
#include "idm_name.h"

#include <strings.h>

enum idm_name_fault
idm_name_check(const char *name, size_t len)
{
    if (len == 0)
        return IDM_NAME_EMPTY;
    if (len > IDM_NAME_MAX)
        return IDM_NAME_TOO_LONG;
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)name[i];
        bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                  c == '_' || c == '-';
        if (!ok)
            return IDM_NAME_BAD_CHAR;
    }
    return IDM_NAME_OK;
}

const char *
idm_name_fault_message(enum idm_name_fault fault)
{
    switch (fault) {
    case IDM_NAME_OK:
        return "valid name";
    case IDM_NAME_EMPTY:
        return "a name must not be empty";
    case IDM_NAME_TOO_LONG:
        return "a name must be at most 128 characters long (the server's limit)";
    case IDM_NAME_BAD_CHAR:
        return "a name may only contain A-Z, a-z, 0-9, '_' and '-'";
    }
    return "invalid name";
}

bool
idm_name_equal(const char *a, const char *b)
{
    return strcasecmp(a, b) == 0;
}

const char *
idm_name_fault_rule(enum idm_name_fault fault)
{
    return fault == IDM_NAME_TOO_LONG ? "R-API-NAME-LENGTH" : "R-NAME-1";
}
