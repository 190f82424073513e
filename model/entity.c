/*
 * Entities: one field table per kind, one table-driven validator walking them, the taxonomy
 * table, references and the metamaterial merge; see idm_entity.h.
 */
#include "idm_entity.h"
#include "idm_json.h"
#include "idm_name.h"
#include "idm_util.h"

#include <float.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* ---- field tables --------------------------------------------------------------------- */

enum field_type {
    T_NAME,       /* the entity's own name (R-NAME-1) */
    T_NUMBER,     /* a JSON number in [min, max]; (min, max] with F_MIN_EXCL; not 0: F_NONZERO */
    T_BOOL,       /* true or false */
    T_REF,        /* the name of an entity of kind ref */
    T_OBJECT,     /* an object of the fields in sub */
    T_MAPPING,    /* an inline mapping (sub) or the name of a mapping (ref) */
    T_TAXONOMY,   /* see check_taxonomy */
    T_EXTENSIONS, /* any object, kept verbatim */
    T_STD_EDGE,   /* an integer power of two in [min, max]; 1024 or 2048 recommended */
};

#define F_REQUIRED 1u
#define F_MIN_EXCL 2u
#define F_NONZERO 4u /* 0 itself is refused */

struct table;

struct field {
    const char *name;
    enum field_type type;
    unsigned flags;
    const char *rule; /* of value faults; NULL: the enclosing field's */
    double min, max;
    enum idm_kind ref;
    const struct table *sub;
};

struct table {
    const struct field *fields;
    size_t count; /* at most 32: a bit per field tracks which were seen */
};

#define COUNT(a) (sizeof(a) / sizeof((a)[0]))
#define FIELD_NAME                                                                                 \
    {                                                                                              \
        .name = "Name", .type = T_NAME, .rule = "R-NAME-1"                                         \
    }
#define FIELD_NUMBER(n, r, lo, hi, fl)                                                             \
    {                                                                                              \
        .name = n, .type = T_NUMBER, .flags = fl, .rule = r, .min = lo, .max = hi                  \
    }
#define FIELD_REF(n, k)                                                                            \
    {                                                                                              \
        .name = n, .type = T_REF, .rule = "R-NAME-1", .ref = k                                     \
    }
#define FIELD_OBJECT(n, r, t)                                                                      \
    {                                                                                              \
        .name = n, .type = T_OBJECT, .rule = r, .sub = &t                                          \
    }
#define FIELD_MAPPING                                                                              \
    {                                                                                              \
        .name = "Mapping", .type = T_MAPPING, .rule = "R-NAME-1", .ref = IDM_MAPPING,              \
        .sub = &mapping_inline                                                                     \
    }
#define FIELD_BOOL(n)                                                                              \
    {                                                                                              \
        .name = n, .type = T_BOOL                                                                  \
    }
#define FIELD_EXTENSIONS                                                                           \
    {                                                                                              \
        .name = "Extensions", .type = T_EXTENSIONS                                                 \
    }

static const struct field colour_fields[] = {
    FIELD_NUMBER("Red", NULL, 0, 1, F_REQUIRED),
    FIELD_NUMBER("Green", NULL, 0, 1, F_REQUIRED),
    FIELD_NUMBER("Blue", NULL, 0, 1, F_REQUIRED),
};
static const struct table colour = {colour_fields, COUNT(colour_fields)};

static const struct field size_fields[] = {
    FIELD_NUMBER("Width", NULL, 0, DBL_MAX, F_REQUIRED | F_MIN_EXCL),
    FIELD_NUMBER("Height", NULL, 0, DBL_MAX, F_REQUIRED | F_MIN_EXCL),
};
static const struct table size = {size_fields, COUNT(size_fields)};

/* A mapping entity; without its first field (Name) the inline form. A scale of 0 would
 * collapse the texture to a line; a negative factor mirrors it, which a factor may do. */
static const struct field mapping_fields[] = {
    FIELD_NAME,
    FIELD_NUMBER("TranslationS", "R-MAP-1", -DBL_MAX, DBL_MAX, 0),
    FIELD_NUMBER("TranslationT", "R-MAP-1", -DBL_MAX, DBL_MAX, 0),
    FIELD_NUMBER("Rotation", "R-MAP-1", -DBL_MAX, DBL_MAX, 0),
    FIELD_NUMBER("ScaleS", "R-MAP-1", -DBL_MAX, DBL_MAX, F_NONZERO),
    FIELD_NUMBER("ScaleT", "R-MAP-1", -DBL_MAX, DBL_MAX, F_NONZERO),
    FIELD_EXTENSIONS,
};
static const struct table mapping_inline = {mapping_fields + 1, COUNT(mapping_fields) - 1};

/* The material parameters of R-PAR, which a metamaterial may carry too ("Metamaterialien
 * koennen prinzipiell alle der oben genannten Komponenten beschreiben"). */
#define MATERIAL_PARAMETERS                                                                        \
    FIELD_NUMBER("Ambient", "R-PAR-1", 0, 1, 0), FIELD_OBJECT("Diffuse", "R-PAR-1", colour),       \
        FIELD_OBJECT("Specular", "R-PAR-1", colour),                                               \
        FIELD_NUMBER("Shininess", "R-PAR-1", 1, DBL_MAX, 0),                                       \
        FIELD_OBJECT("Emission", "R-PAR-1", colour), FIELD_NUMBER("Alpha", "R-PAR-1", 0, 1, 0),    \
        FIELD_REF("DiffuseMap", IDM_TEXTURE), FIELD_REF("RoughnessMap", IDM_TEXTURE),              \
        FIELD_REF("MetalnessMap", IDM_TEXTURE), FIELD_REF("NormalMap", IDM_TEXTURE),               \
        FIELD_REF("SheenMap", IDM_TEXTURE), FIELD_REF("AlphaMap", IDM_TEXTURE),                    \
        FIELD_REF("DiffuseDeltaMap", IDM_TEXTURE), FIELD_REF("RoughnessDeltaMap", IDM_TEXTURE),    \
        FIELD_MAPPING, FIELD_OBJECT("Size", "R-SIZE-1", size)

/* Overlay is allowed on the material itself: the spec calls it "der Materialparameter
 * 'Overlay'" where AlphaMap requires it. DoNotRescale, DeltaMapping, SheenMapping and the
 * Taxonomy ("ein besonderer Metamaterial-Parameter") stay the metamaterial's. */
static const struct field material_fields[] = {
    FIELD_NAME,
    MATERIAL_PARAMETERS,
    FIELD_BOOL("Overlay"),
    FIELD_REF("Metamaterial", IDM_METAMATERIAL),
    FIELD_EXTENSIONS,
};

/* Every field but Name and Extensions carries over in idm_material_resolve. */
static const struct field metamaterial_fields[] = {
    FIELD_NAME,
    MATERIAL_PARAMETERS,
    FIELD_REF("DeltaMapping", IDM_MAPPING),
    FIELD_REF("SheenMapping", IDM_MAPPING),
    FIELD_BOOL("DoNotRescale"),
    FIELD_BOOL("Overlay"),
    {.name = "Taxonomy", .type = T_TAXONOMY},
    FIELD_EXTENSIONS,
};

/* Map parameter -> the map it names within its texture (R-TEX-5), as image files spell it. */
static const struct {
    const char *param, *image;
} map_images[] = {
    {"DiffuseMap", "diffuse"},
    {"RoughnessMap", "roughness"},
    {"MetalnessMap", "metalness"},
    {"NormalMap", "normals"},
    {"SheenMap", "sheen"},
    {"AlphaMap", "alpha"},
    {"DiffuseDeltaMap", "diffuse_delta"},
    {"RoughnessDeltaMap", "roughness_delta"},
};
_Static_assert(COUNT(map_images) == IDM_MAP_COUNT, "IDM_MAP_COUNT");

/* StdEdge is ours, not the spec's: the std derivative's longer edge (design.md). */
static const struct field texture_fields[] = {
    FIELD_NAME,
    FIELD_MAPPING,
    FIELD_OBJECT("PatchSize", "R-TEX-7", size),
    {.name = "StdEdge",
     .type = T_STD_EDGE,
     .rule = "R-TEX-2",
     .min = IDM_STD_EDGE_MIN,
     .max = IDM_STD_EDGE_MAX},
    FIELD_EXTENSIONS,
};

struct kind_info {
    const char *name;
    const char *key;
    struct table table;
};

static const struct kind_info kinds[IDM_KIND_COUNT] = {
    [IDM_MATERIAL] = {"material", "Materials", {material_fields, COUNT(material_fields)}},
    [IDM_METAMATERIAL] = {"metamaterial",
                          "Metamaterials",
                          {metamaterial_fields, COUNT(metamaterial_fields)}},
    [IDM_MAPPING] = {"mapping", "Mappings", {mapping_fields, COUNT(mapping_fields)}},
    [IDM_TEXTURE] = {"texture", "Textures", {texture_fields, COUNT(texture_fields)}},
};

_Static_assert(COUNT(material_fields) <= 32, "a bit per field in check_object");
_Static_assert(COUNT(metamaterial_fields) <= 32, "a bit per field in check_object");

static bool
kind_ok(enum idm_kind kind)
{
    return (unsigned)kind < IDM_KIND_COUNT;
}

const char *
idm_kind_name(enum idm_kind kind)
{
    return kind_ok(kind) ? kinds[kind].name : "entity";
}

const char *
idm_kind_key(enum idm_kind kind)
{
    return kind_ok(kind) ? kinds[kind].key : "";
}

/* ---- taxonomy table (R-TAX-1) --------------------------------------------------------- */

/* Properties beyond mat and coa; col is a string "r, g, b" with each channel in [min, max]. */
struct tax_prop {
    const char *key;
    double min, max, def;
};

static const struct tax_prop tax_props[] = {
    {"rou", 0, 1, 0.5}, {"bri", 0, 1, 0.5}, {"con", 0, 1, 0.5},
    {"col", 0, 1, 0},   {"fre", 0, 2, 1},   {"ref", 0.01, 3, 1},
};
#define TAX_COL 3
#define TAX_COL_DEFAULT "0.5, 0.5, 0.6"
#define TAX_PROPS COUNT(tax_props)

/* Code lists are space-separated words; "" where the spec has none. */
struct tax_class {
    const char *name;
    const char *mats;
    const char *coas;
    const char *props;
};

static const struct tax_class tax_classes[] = {
    {"wood", "oak beech spruc pine maple chry teak", "nc wa sh fi oi pu ep", "rou bri con"},
    {"metal", "alu hqust iron coppr brass gold silvr chro", "nc fi pu ep el an pc", "rou bri col"},
    {"plastic", "pvc polye", "", "rou"},
    {"mineral", "ceram marbl concr", "", ""},
    {"cover", "leath fabri velv", "", "rou fre"},
    {"transparent", "glass", "", "rou ref"},
    {"other", "paper", "nc oi fi sh", ""},
};

/* What check_taxonomy found valid, for idm_taxonomy_resolve. */
struct tax_values {
    const struct tax_class *cls; /* NULL when mat is missing or unknown */
    const char *mat, *coa;       /* into the document; coa NULL when not given */
    unsigned given;              /* bit i: tax_props[i] was given and valid */
    double num[TAX_PROPS];
    const char *col;
};

static bool
word_in(const char *words, const char *word)
{
    size_t n = strlen(word);
    for (const char *p = words; n && *p;) {
        size_t len = strcspn(p, " ");
        if (len == n && memcmp(p, word, n) == 0)
            return true;
        p += len + (p[len] == ' ');
    }
    return false;
}

/* ---- validation context: the current pointer, the report ------------------------------ */

struct ctx {
    struct idm_report *report; /* NULL: only count errors */
    size_t errors;
    bool nomem;
    bool name_required;
    char *path; /* the JSON pointer of what is being checked */
    size_t len, cap;
};

static bool
path_reserve(struct ctx *c, size_t more)
{
    if (c->len + more < c->cap)
        return true;
    size_t cap = c->cap ? c->cap : 64;
    while (cap <= c->len + more)
        cap *= 2;
    char *grown = realloc(c->path, cap);
    if (!grown) {
        c->nomem = true;
        return false;
    }
    c->path = grown;
    c->cap = cap;
    return true;
}

/* Appends "/" and seg escaped by RFC 6901 (~ as ~0, / as ~1); returns what path_pop needs. */
static size_t
path_push(struct ctx *c, const char *seg)
{
    size_t old = c->len;
    if (!path_reserve(c, 1 + 2 * strlen(seg)))
        return old;
    c->path[c->len++] = '/';
    c->len += idm_pointer_escape(c->path + c->len, seg);
    return old;
}

static void
path_pop(struct ctx *c, size_t len)
{
    if (c->path) {
        c->len = len;
        c->path[len] = '\0';
    }
}

static void
ctx_start(struct ctx *c, struct idm_report *report, const char *prefix)
{
    memset(c, 0, sizeof *c);
    c->report = report;
    prefix = prefix ? prefix : "";
    if (path_reserve(c, strlen(prefix))) {
        memcpy(c->path, prefix, strlen(prefix) + 1);
        c->len = strlen(prefix);
    }
}

static enum idm_result
ctx_finish(struct ctx *c)
{
    free(c->path);
    return c->nomem ? IDM_NOMEM : c->errors ? IDM_INVALID : IDM_OK;
}

static void issue(struct ctx *c, enum idm_severity severity, const char *rule, const char *fmt, ...)
    IDM_PRINTF(4, 5);

static void
issue(struct ctx *c, enum idm_severity severity, const char *rule, const char *fmt, ...)
{
    if (severity == IDM_ERROR)
        c->errors++;
    if (!c->report)
        return;
    va_list ap;
    va_start(ap, fmt);
    if (idm_report_vadd(c->report, severity, rule, c->path ? c->path : "", fmt, ap) != IDM_OK)
        c->nomem = true;
    va_end(ap);
}

static const char *
json_type(const cJSON *v)
{
    if (cJSON_IsObject(v))
        return "an object";
    if (cJSON_IsArray(v))
        return "an array";
    if (cJSON_IsString(v))
        return "a string";
    if (cJSON_IsNumber(v))
        return "a number";
    if (cJSON_IsBool(v))
        return "a boolean";
    if (cJSON_IsNull(v))
        return "null";
    return "an invalid value";
}

static void
type_error(struct ctx *c, const char *rule, const char *label, const char *want, const cJSON *v)
{
    issue(c, IDM_ERROR, rule, "%s must be %s (got %s)", label, want, json_type(v));
}

static bool
check_range(struct ctx *c, const char *rule, const char *label, double v, double min, double max,
            bool min_excl)
{
    if ((min_excl ? v > min : v >= min) && v <= max)
        return true;
    char range[80];
    if (min == -DBL_MAX && max == DBL_MAX)
        snprintf(range, sizeof range, "a finite number");
    else if (max == DBL_MAX)
        snprintf(range, sizeof range, "%s %.15g", min_excl ? ">" : ">=", min);
    else
        snprintf(range, sizeof range, "in %c%.15g, %.15g]", min_excl ? '(' : '[', min, max);
    issue(c, IDM_ERROR, rule, "%s must be %s (got %.15g)", label, range, v);
    return false;
}

/* ---- taxonomy ------------------------------------------------------------------------- */

/* An optionally signed decimal without exponent; advances *sp past it. Written out rather
 * than strtod, which follows the process locale. */
static bool
parse_decimal(const char **sp, double *out)
{
    const char *s = *sp;
    bool neg = *s == '-';
    s += *s == '-' || *s == '+';
    double v = 0, scale = 1;
    int digits = 0;
    for (; *s >= '0' && *s <= '9'; s++, digits++)
        v = 10 * v + (*s - '0');
    if (*s == '.')
        for (s++; *s >= '0' && *s <= '9'; s++, digits++, scale *= 10)
            v = 10 * v + (*s - '0');
    if (!digits)
        return false;
    *out = (neg ? -v : v) / scale;
    *sp = s;
    return true;
}

static const char *
skip_spaces(const char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    return s;
}

/* n decimals separated by commas, spaces around each allowed, nothing else. */
static bool
parse_decimals(const char *s, double *out, int n)
{
    for (int i = 0; i < n; i++) {
        s = skip_spaces(s);
        if (!parse_decimal(&s, &out[i]))
            return false;
        s = skip_spaces(s);
        if (i + 1 < n && *s++ != ',')
            return false;
    }
    return *s == '\0';
}

static void
check_tax_prop(struct ctx *c, const cJSON *v, size_t i, const char *label, struct tax_values *out)
{
    const struct tax_prop *p = &tax_props[i];
    struct idm_echo e;
    if (i == TAX_COL) {
        double rgb[3];
        bool ok = cJSON_IsString(v) && parse_decimals(v->valuestring, rgb, 3);
        for (int k = 0; ok && k < 3; k++)
            ok = rgb[k] >= p->min && rgb[k] <= p->max;
        if (ok) {
            out->col = v->valuestring;
            out->given |= 1u << i;
        } else if (cJSON_IsString(v)) {
            issue(c, IDM_ERROR, "R-TAX-1",
                  "%s must be a string \"r, g, b\" with each in [0, 1] (got \"%s\")", label,
                  idm_echo(&e, v->valuestring));
        } else {
            type_error(c, "R-TAX-1", label, "a string \"r, g, b\"", v);
        }
        return;
    }
    double num;
    if (cJSON_IsNumber(v)) {
        num = v->valuedouble;
    } else if (!cJSON_IsString(v) || !parse_decimals(v->valuestring, &num, 1)) {
        type_error(c, "R-TAX-1", label, "a number or a numeric string", v);
        return;
    }
    if (check_range(c, "R-TAX-1", label, num, p->min, p->max, false)) {
        out->num[i] = num;
        out->given |= 1u << i;
    }
}

/* Slot of a taxonomy member: 0 mat, 1 coa, 2 + i for tax_props[i], -1 for anything else. */
static int
tax_slot(const char *key)
{
    if (strcmp(key, "mat") == 0)
        return 0;
    if (strcmp(key, "coa") == 0)
        return 1;
    for (size_t i = 0; i < TAX_PROPS; i++)
        if (strcmp(key, tax_props[i].key) == 0)
            return 2 + (int)i;
    return -1;
}

static const struct tax_class *
check_tax_mat(struct ctx *c, const cJSON *tax, const char *owner)
{
    const cJSON *mat = cJSON_GetObjectItemCaseSensitive(tax, "mat");
    size_t at = path_push(c, "mat");
    const struct tax_class *cls = NULL;
    for (size_t i = 0; cJSON_IsString(mat) && !cls && i < COUNT(tax_classes); i++)
        if (word_in(tax_classes[i].mats, mat->valuestring))
            cls = &tax_classes[i];
    if (!mat) {
        issue(c, IDM_ERROR, "R-TAX-1", "%s.mat is required: it decides the material class", owner);
    } else if (!cJSON_IsString(mat)) {
        char label[64];
        snprintf(label, sizeof label, "%s.mat", owner);
        type_error(c, "R-TAX-1", label, "a string", mat);
    } else if (!cls) {
        char known[400] = "";
        for (size_t i = 0; i < COUNT(tax_classes); i++)
            snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s: %s", i ? "; " : "",
                     tax_classes[i].name, tax_classes[i].mats);
        struct idm_echo e;
        issue(c, IDM_ERROR, "R-TAX-1", "%s.mat '%s' is not a material code (%s)", owner,
              idm_echo(&e, mat->valuestring), known);
    }
    path_pop(c, at);
    return cls;
}

/* mat decides the class, the class which codes and properties may appear (R-TAX-1). */
static void
check_taxonomy(struct ctx *c, const cJSON *tax, const char *owner, struct tax_values *out)
{
    memset(out, 0, sizeof *out);
    const struct tax_class *cls = check_tax_mat(c, tax, owner);
    if (!cls)
        return;
    out->cls = cls;
    out->mat = cJSON_GetObjectItemCaseSensitive(tax, "mat")->valuestring;
    unsigned seen = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, tax)
    {
        const char *key = m->string ? m->string : "";
        int slot = tax_slot(key);
        bool allowed =
            slot == 0 || (slot == 1 && *cls->coas) || (slot >= 2 && word_in(cls->props, key));
        char label[64];
        struct idm_echo e;
        snprintf(label, sizeof label, "%s.%s", owner, idm_echo(&e, key));
        size_t at = path_push(c, key);
        if (!allowed) {
            issue(c, IDM_ERROR, "R-TAX-1", "%s is not allowed for %s (allowed: mat%s%s%s)", label,
                  cls->name, *cls->coas ? " coa" : "", *cls->props ? " " : "", cls->props);
        } else if (seen & (1u << slot)) {
            issue(c, IDM_ERROR, "R-TAX-1", "%s is given twice", label);
        } else if (slot == 1 && !(cJSON_IsString(m) && word_in(cls->coas, m->valuestring))) {
            if (cJSON_IsString(m))
                issue(c, IDM_ERROR, "R-TAX-1", "%s '%s' is not a coating of %s (allowed: %s)",
                      label, idm_echo(&e, m->valuestring), cls->name, cls->coas);
            else
                type_error(c, "R-TAX-1", label, "a string", m);
        } else if (slot == 1) {
            out->coa = m->valuestring;
        } else if (slot >= 2) {
            check_tax_prop(c, m, (size_t)slot - 2, label, out);
        }
        if (slot >= 0)
            seen |= 1u << slot;
        path_pop(c, at);
    }
}

enum idm_result
idm_taxonomy_resolve(const cJSON *taxonomy, cJSON **out)
{
    if (!out)
        return IDM_BADARG;
    *out = NULL;
    if (!taxonomy)
        return IDM_BADARG;
    if (!cJSON_IsObject(taxonomy))
        return IDM_INVALID;
    struct ctx c;
    ctx_start(&c, NULL, NULL);
    struct tax_values v;
    check_taxonomy(&c, taxonomy, "Taxonomy", &v);
    enum idm_result res = ctx_finish(&c);
    if (res != IDM_OK)
        return res;
    cJSON *o = cJSON_CreateObject();
    bool ok = o && idm_json_add(o, "mat", cJSON_CreateString(v.mat)) &&
              (!v.coa || idm_json_add(o, "coa", cJSON_CreateString(v.coa)));
    for (size_t i = 0; ok && i < TAX_PROPS; i++) {
        const struct tax_prop *p = &tax_props[i];
        bool given = v.given & (1u << i);
        if (!word_in(v.cls->props, p->key))
            continue;
        if (i == TAX_COL)
            ok = idm_json_add(o, p->key, cJSON_CreateString(given ? v.col : TAX_COL_DEFAULT));
        else
            ok = idm_json_add(o, p->key, cJSON_CreateNumber(given ? v.num[i] : p->def));
    }
    if (!ok) {
        cJSON_Delete(o);
        return IDM_NOMEM;
    }
    *out = o;
    return IDM_OK;
}

/* ---- the table-driven validator ------------------------------------------------------- */

static void check_object(struct ctx *c, const cJSON *obj, const struct table *t, const char *owner,
                         bool top, const char *rule);

/* The JSON types each field type accepts, and how a message names them. */
static const struct {
    int types;
    const char *want; /* NULL: "the name of a <kind>" */
} shapes[] = {
    [T_NAME] = {cJSON_String, "a string"},
    [T_NUMBER] = {cJSON_Number, "a number"},
    [T_BOOL] = {cJSON_True | cJSON_False, "true or false"},
    [T_REF] = {cJSON_String, NULL},
    [T_OBJECT] = {cJSON_Object, "an object"},
    [T_MAPPING] = {cJSON_String | cJSON_Object, "a mapping object or the name of a mapping"},
    [T_TAXONOMY] = {cJSON_Object, "an object"},
    [T_EXTENSIONS] = {cJSON_Object, "an object"},
    [T_STD_EDGE] = {cJSON_Number, "an integer"},
};

static void
check_name_value(struct ctx *c, const cJSON *v, const struct field *f, const char *label)
{
    enum idm_name_fault fault = idm_name_check(v->valuestring, strlen(v->valuestring));
    struct idm_echo e;
    if (fault != IDM_NAME_OK)
        issue(c, IDM_ERROR, idm_name_fault_rule(fault), "%s '%s' is not a valid name: %s", label,
              idm_echo(&e, v->valuestring), idm_name_fault_message(fault));
}

static void
check_std_edge(struct ctx *c, const cJSON *v, const struct field *f, const char *label)
{
    double edge = v->valuedouble;
    bool ok = edge >= f->min && edge <= f->max && edge == (double)(long)edge &&
              ((long)edge & ((long)edge - 1)) == 0;
    if (!ok)
        issue(c, IDM_ERROR, f->rule, "%s must be a power of two in [%g, %g] (got %.15g)", label,
              f->min, f->max, edge);
    else if (edge != 1024 && edge != 2048)
        issue(c, IDM_WARNING, "R-TEX-6",
              "%s should be 1024, or 2048 for large fabric patterns (got %g)", label, edge);
}

/* The JSON type first (R-IDX-1), then what the field type means. */
static void
check_value(struct ctx *c, const cJSON *v, const struct field *f, const char *label,
            const char *rule)
{
    if (!(v->type & 0xFF & shapes[f->type].types)) {
        char want[64];
        snprintf(want, sizeof want, "the name of a %s", kinds[f->ref].name);
        type_error(c, "R-IDX-1", label, shapes[f->type].want ? shapes[f->type].want : want, v);
        return;
    }
    struct tax_values unused;
    switch (f->type) {
    case T_NAME:
    case T_REF:
        check_name_value(c, v, f, label);
        break;
    case T_MAPPING:
        if (cJSON_IsString(v))
            check_name_value(c, v, f, label);
        else
            check_object(c, v, f->sub, label, false, NULL);
        break;
    case T_NUMBER:
        if (check_range(c, rule, label, v->valuedouble, f->min, f->max, f->flags & F_MIN_EXCL) &&
            (f->flags & F_NONZERO) && v->valuedouble == 0)
            issue(c, IDM_ERROR, rule, "%s must not be 0 (a negative factor mirrors) (got 0)",
                  label);
        break;
    case T_OBJECT:
        check_object(c, v, f->sub, label, false, rule);
        break;
    case T_TAXONOMY:
        check_taxonomy(c, v, label, &unused);
        break;
    case T_STD_EDGE:
        check_std_edge(c, v, f, label);
        break;
    case T_BOOL:
    case T_EXTENSIONS:
        break;
    }
}

static void
unknown_member(struct ctx *c, const struct table *t, const char *key, const char *owner, bool top)
{
    struct idm_echo e;
    const char *like = NULL;
    for (size_t i = 0; i < t->count && !like; i++)
        if (strcasecmp(key, t->fields[i].name) == 0)
            like = t->fields[i].name;
    issue(c, IDM_ERROR, "R-IDX-1", "'%s' is not a member of %s%s%s%s%s", idm_echo(&e, key),
          top ? "a " : "", owner, like ? " (did you mean '" : "", like ? like : "",
          like ? "'?)" : "");
}

/* Checks each member of obj against t, then that the required ones are there. owner: the
 * kind's name at the top, else the label of the object ("Diffuse"), for messages. */
static void
check_object(struct ctx *c, const cJSON *obj, const struct table *t, const char *owner, bool top,
             const char *rule)
{
    uint32_t seen = 0;
    char label[96];
    const cJSON *m;
    cJSON_ArrayForEach(m, obj)
    {
        const char *key = m->string ? m->string : "";
        const struct field *f = NULL;
        for (size_t i = 0; i < t->count && !f; i++)
            if (strcmp(key, t->fields[i].name) == 0)
                f = &t->fields[i];
        size_t at = path_push(c, key);
        if (!f) {
            unknown_member(c, t, key, owner, top);
        } else {
            uint32_t bit = UINT32_C(1) << (f - t->fields);
            snprintf(label, sizeof label, "%s%s%s", top ? "" : owner, top ? "" : ".", f->name);
            if (seen & bit)
                issue(c, IDM_ERROR, "R-IDX-1", "%s is given twice", label);
            else
                check_value(c, m, f, label, f->rule ? f->rule : rule);
            seen |= bit;
        }
        path_pop(c, at);
    }
    for (size_t i = 0; i < t->count; i++) {
        const struct field *f = &t->fields[i];
        bool required = (f->flags & F_REQUIRED) || (top && f->type == T_NAME && c->name_required);
        if (!required || (seen & (UINT32_C(1) << i)))
            continue;
        size_t at = path_push(c, f->name);
        issue(c, IDM_ERROR, "R-IDX-1", "%s%s%s is required", top ? "" : owner, top ? "" : ".",
              f->name);
        path_pop(c, at);
    }
}

/* The three channels of a colour member when all are valid: hints on values that are
 * errors already would only add noise. */
static bool
get_rgb(const cJSON *doc, const char *key, double rgb[3])
{
    const cJSON *colour_obj = cJSON_GetObjectItemCaseSensitive(doc, key);
    for (size_t i = 0; i < 3; i++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(colour_obj, colour_fields[i].name);
        if (!cJSON_IsNumber(v) || !(v->valuedouble >= 0 && v->valuedouble <= 1))
            return false;
        rgb[i] = v->valuedouble;
    }
    return true;
}

/* The should-rules of R-PAR, as warnings, on a material's or a metamaterial's own values.
 * Only a material is told that Diffuse is missing: a metamaterial need not carry one. */
static void
check_parameter_hints(struct ctx *c, const cJSON *doc, enum idm_kind kind)
{
    double d[3], e[3];
    bool diffuse = get_rgb(doc, "Diffuse", d);
    const cJSON *ambient = cJSON_GetObjectItemCaseSensitive(doc, "Ambient");
    if (diffuse && cJSON_IsNumber(ambient) && ambient->valuedouble >= 0 &&
        ambient->valuedouble <= 1) {
        double want = 0.3 * d[0] + 0.59 * d[1] + 0.11 * d[2];
        double off = ambient->valuedouble - want;
        if (off > IDM_AMBIENT_TOLERANCE || off < -IDM_AMBIENT_TOLERANCE) {
            size_t at = path_push(c, "Ambient");
            issue(c, IDM_WARNING, "R-PAR-1",
                  "Ambient should be about 0.3 R + 0.59 G + 0.11 B of Diffuse = %.3g, within "
                  "%g (got %.15g)",
                  want, IDM_AMBIENT_TOLERANCE, ambient->valuedouble);
            path_pop(c, at);
        }
    }
    if (kind == IDM_MATERIAL && !cJSON_GetObjectItemCaseSensitive(doc, "Diffuse")) {
        size_t at = path_push(c, "Diffuse");
        issue(c, IDM_WARNING, "R-PAR-1",
              "Diffuse should always be set, also when a DiffuseMap replaces it (e.g. the "
              "texture's mean colour)");
        path_pop(c, at);
    }
    if (get_rgb(doc, "Emission", e) && (e[0] != 0 || e[1] != 0 || e[2] != 0)) {
        size_t at = path_push(c, "Emission");
        issue(c, IDM_WARNING, "R-PAR-1",
              "Emission must be black (0, 0, 0) unless the material is a light source (got "
              "%.15g, %.15g, %.15g)",
              e[0], e[1], e[2]);
        path_pop(c, at);
    }
    const cJSON *alpha = cJSON_GetObjectItemCaseSensitive(doc, "Alpha");
    if (cJSON_IsNumber(alpha) && alpha->valuedouble >= 0 && alpha->valuedouble < 1) {
        size_t at = path_push(c, "Alpha");
        issue(c, IDM_WARNING, "R-PAR-1",
              "Alpha below 1 should be used only in exceptional cases: real-time graphics often "
              "cannot combine transparency correctly (got %.15g)",
              alpha->valuedouble);
        path_pop(c, at);
    }
    const cJSON *alpha_map = cJSON_GetObjectItemCaseSensitive(doc, "AlphaMap");
    if (cJSON_IsString(alpha_map)) {
        size_t at = path_push(c, "AlphaMap");
        issue(c, IDM_WARNING, "R-PAR-1",
              "an AlphaMap should be used only in exceptional cases (seam materials, with "
              "Overlay: true): real-time graphics often cannot combine transparency correctly");
        path_pop(c, at);
    }
}

enum idm_result
idm_entity_validate(enum idm_kind kind, const cJSON *doc, bool name_required, const char *prefix,
                    struct idm_report *report)
{
    if (!kind_ok(kind) || !doc || !report)
        return IDM_BADARG;
    struct ctx c;
    ctx_start(&c, report, prefix);
    c.name_required = name_required;
    if (!cJSON_IsObject(doc)) {
        type_error(&c, "R-IDX-1", kinds[kind].name, "a JSON object", doc);
    } else {
        check_object(&c, doc, &kinds[kind].table, kinds[kind].name, true, NULL);
        if (kind == IDM_MATERIAL || kind == IDM_METAMATERIAL)
            check_parameter_hints(&c, doc, kind);
    }
    return ctx_finish(&c);
}

const char *
idm_entity_name(const cJSON *doc)
{
    const cJSON *name = cJSON_GetObjectItemCaseSensitive(doc, "Name");
    return cJSON_IsString(name) ? name->valuestring : NULL;
}

bool
idm_entity_name_agrees(const cJSON *doc, const char *url_name)
{
    if (!cJSON_GetObjectItemCaseSensitive(doc, "Name"))
        return true;
    const char *name = idm_entity_name(doc);
    return name && url_name && idm_name_equal(name, url_name);
}

/* ---- references ----------------------------------------------------------------------- */

enum idm_result
idm_entity_refs(enum idm_kind kind, const cJSON *doc, const char *prefix, struct idm_refs *out)
{
    if (!out)
        return IDM_BADARG;
    out->items = NULL;
    out->count = 0;
    if (!kind_ok(kind) || !cJSON_IsObject(doc))
        return IDM_BADARG;
    const struct table *t = &kinds[kind].table;
    out->items = calloc(t->count, sizeof *out->items);
    if (!out->items)
        return IDM_NOMEM;
    for (size_t i = 0; i < t->count; i++) {
        const struct field *f = &t->fields[i];
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(doc, f->name);
        if ((f->type != T_REF && f->type != T_MAPPING) || !cJSON_IsString(v) ||
            idm_name_check(v->valuestring, strlen(v->valuestring)) != IDM_NAME_OK)
            continue;
        char member[32];
        snprintf(member, sizeof member, "/%s", f->name);
        struct idm_ref *ref = &out->items[out->count];
        ref->pointer = idm_str_cat(prefix ? prefix : "", member);
        if (!ref->pointer) {
            idm_refs_cleanup(out);
            return IDM_NOMEM;
        }
        ref->role = f->name;
        ref->target = v->valuestring;
        ref->kind = f->ref;
        out->count++;
    }
    return IDM_OK;
}

void
idm_refs_cleanup(struct idm_refs *refs)
{
    for (size_t i = 0; i < refs->count; i++)
        free(refs->items[i].pointer);
    free(refs->items);
    refs->items = NULL;
    refs->count = 0;
}

/* ---- metamaterial merge --------------------------------------------------------------- */

enum idm_result
idm_material_resolve(const cJSON *material, const cJSON *metamaterial, cJSON **out)
{
    if (!out)
        return IDM_BADARG;
    *out = NULL;
    if (!cJSON_IsObject(material) || (metamaterial && !cJSON_IsObject(metamaterial)))
        return IDM_BADARG;
    cJSON *view = cJSON_Duplicate(material, true);
    if (!view)
        return IDM_NOMEM;
    const struct table *t = &kinds[IDM_METAMATERIAL].table;
    for (size_t i = 0; metamaterial && i < t->count; i++) {
        const struct field *f = &t->fields[i];
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(metamaterial, f->name);
        if (f->type == T_NAME || f->type == T_EXTENSIONS || !v ||
            cJSON_GetObjectItemCaseSensitive(view, f->name))
            continue;
        if (!idm_json_add(view, f->name, cJSON_Duplicate(v, true))) {
            cJSON_Delete(view);
            return IDM_NOMEM;
        }
    }
    *out = view;
    return IDM_OK;
}

/* ---- rules across entities: effective values, images ---------------------------------- */

const char *
idm_map_image(const char *param)
{
    for (size_t i = 0; param && i < COUNT(map_images); i++)
        if (strcmp(param, map_images[i].param) == 0)
            return map_images[i].image;
    return NULL;
}

const char *
idm_map_param(size_t i)
{
    return i < COUNT(map_images) ? map_images[i].param : NULL;
}

/* The material's member key if it has one, else the metamaterial's (R-META-1). */
static const cJSON *
effective(const cJSON *material, const cJSON *metamaterial, const char *key, bool *from_meta)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(material, key);
    *from_meta = !v && metamaterial;
    return v ? v : cJSON_GetObjectItemCaseSensitive(metamaterial, key);
}

/* The effective AlphaMap when the effective Overlay is not true (the rule is broken), else
 * NULL. *from_meta: the AlphaMap is the metamaterial's. */
static const char *
alpha_map_without_overlay(const cJSON *material, const cJSON *metamaterial, bool *from_meta)
{
    bool overlay_from_meta;
    const cJSON *map = effective(material, metamaterial, "AlphaMap", from_meta);
    const cJSON *overlay = effective(material, metamaterial, "Overlay", &overlay_from_meta);
    return cJSON_IsString(map) && !cJSON_IsTrue(overlay) ? map->valuestring : NULL;
}

static enum idm_result add_at(struct idm_report *report, enum idm_severity severity,
                              const char *rule, const char *prefix, const char *member,
                              const char *fmt, ...) IDM_PRINTF(6, 7);

/* idm_report_add at prefix + member. */
static enum idm_result
add_at(struct idm_report *report, enum idm_severity severity, const char *rule, const char *prefix,
       const char *member, const char *fmt, ...)
{
    char *pointer = idm_str_cat(prefix ? prefix : "", member);
    if (!pointer) {
        report->nomem = true;
        return IDM_NOMEM;
    }
    va_list ap;
    va_start(ap, fmt);
    enum idm_result r = idm_report_vadd(report, severity, rule, pointer, fmt, ap);
    va_end(ap);
    free(pointer);
    return r;
}

enum idm_result
idm_material_check(const cJSON *material, const cJSON *metamaterial, const char *prefix,
                   struct idm_report *report)
{
    if (!cJSON_IsObject(material) || (metamaterial && !cJSON_IsObject(metamaterial)) || !report)
        return IDM_BADARG;
    bool from_meta;
    const char *map = alpha_map_without_overlay(material, metamaterial, &from_meta);
    if (!map)
        return IDM_OK;
    const cJSON *overlay = cJSON_GetObjectItemCaseSensitive(material, "Overlay");
    struct idm_echo e;
    enum idm_result r =
        add_at(report, IDM_ERROR, "R-PAR-1", prefix, "/Overlay",
               "AlphaMap '%s'%s is set, so Overlay must be true (an alpha map is for seam "
               "materials, raised over the geometry); Overlay is %s",
               idm_echo(&e, map), from_meta ? " (from the metamaterial)" : "",
               cJSON_IsFalse(overlay) ? "false" : "not true in the material or its metamaterial");
    return r == IDM_NOMEM ? IDM_NOMEM : IDM_INVALID;
}

enum idm_result
idm_metamaterial_check_referrer(const cJSON *metamaterial, const cJSON *material,
                                const char *material_name, const char *prefix,
                                struct idm_report *report)
{
    if (!cJSON_IsObject(metamaterial) || !cJSON_IsObject(material) || !material_name || !report)
        return IDM_BADARG;
    bool from_meta;
    const char *map = alpha_map_without_overlay(material, metamaterial, &from_meta);
    if (!map)
        return IDM_OK;
    struct idm_echo e;
    enum idm_result r = add_at(
        report, IDM_ERROR, "R-PAR-1", prefix, from_meta ? "/AlphaMap" : "/Overlay",
        "material '%s' would have AlphaMap '%s' (%s) without Overlay: true; set Overlay here "
        "or in the material",
        material_name, idm_echo(&e, map), from_meta ? "from this metamaterial" : "its own");
    return r == IDM_NOMEM ? IDM_NOMEM : IDM_INVALID;
}

enum idm_result
idm_image_hints(const cJSON *doc, const struct idm_map_fact *facts, size_t n, const char *prefix,
                struct idm_report *report)
{
    if (!cJSON_IsObject(doc) || (n && !facts) || !report)
        return IDM_BADARG;
    enum idm_result res = IDM_OK;
    for (size_t i = 0; i < n && res == IDM_OK; i++) {
        const struct idm_map_fact *f = &facts[i];
        const char *image = idm_map_image(f->param);
        char member[32];
        if (!image || !f->texture)
            return IDM_BADARG;
        snprintf(member, sizeof member, "/%s", f->param);
        if (!f->has_image) {
            res = add_at(report, IDM_WARNING, "R-TEX-5", prefix, member,
                         "%s names the %s map of texture '%s', which has no %s image yet "
                         "(upload %s_std.jpg or another %s_<res>.<ext> to it)",
                         f->param, image, f->texture, image, image, image);
            continue;
        }
        double d[3];
        if (!f->has_mean || strcmp(f->param, "DiffuseMap") != 0 || !get_rgb(doc, "Diffuse", d))
            continue;
        /* within the tolerance inclusive; 1e-9 absorbs the rounding of 0.55 - 0.5 */
        const double tol = IDM_DIFFUSE_MEAN_TOLERANCE + 1e-9;
        bool off = false;
        for (int c = 0; c < 3; c++)
            off |= d[c] - f->mean[c] > tol || f->mean[c] - d[c] > tol;
        if (off)
            res = add_at(report, IDM_WARNING, "R-PAR-1", prefix, "/Diffuse",
                         "Diffuse (%.3g, %.3g, %.3g) should equal the mean colour of the "
                         "diffuse texture '%s' (%s: %.3g, %.3g, %.3g), within %g per channel",
                         d[0], d[1], d[2], f->texture, f->file ? f->file : "diffuse image",
                         f->mean[0], f->mean[1], f->mean[2], IDM_DIFFUSE_MEAN_TOLERANCE);
    }
    return res;
}

const char *
idm_taxonomy_class(const char *mat)
{
    for (size_t i = 0; mat != NULL && i < COUNT(tax_classes); i++)
        if (word_in(tax_classes[i].mats, mat))
            return tax_classes[i].name;
    return NULL;
}

uint32_t
idm_texture_std_edge(const char *text, size_t len)
{
    static const char *const names[] = {"StdEdge"};
    const struct idm_json_limits limits = {.max_depth = 4, .max_nodes = 256};
    cJSON *doc = NULL;
    if (text == NULL || idm_json_pick(text, len, names, 1, &limits, &doc, NULL) != IDM_JSON_OK)
        return 0;
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(doc, "StdEdge");
    uint32_t edge = 0;
    if (cJSON_IsNumber(e) && e->valuedouble >= IDM_STD_EDGE_MIN &&
        e->valuedouble <= IDM_STD_EDGE_MAX && e->valuedouble == (double)(uint32_t)e->valuedouble) {
        uint32_t v = (uint32_t)e->valuedouble;
        if ((v & (v - 1)) == 0)
            edge = v;
    }
    cJSON_Delete(doc);
    return edge;
}
