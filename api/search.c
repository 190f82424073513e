/*
 * GET /v1/materials: search across every project the caller may read (public ones; with a
 * token also its project, or all with a token for every project). Filters: q (words of the
 * material's name and of its project's name and title, every word must match; a word ending
 * in '*' is a prefix), class, mat, coa, the numeric taxonomy ranges (rou_min, rou_max, bri_*,
 * con_*, fre_*, ref_*, on the effective taxonomy with the class's defaults), profile, has_map,
 * project. Hits come in a stable order, the order the materials were first stored, paged with
 * limit and cursor; relevance does not reorder them, q only filters. Visibility is part of the
 * query itself, so a page is never filtered after the fact.
 *
 * Also the search facts function (api_search.h) db/ calls for every written material.
 */
#include "api_search.h"
#include "handlers.h"

#include "db_search.h"
#include "db_tokens.h"
#include "idm_entity.h"
#include "idm_name.h"
#include "idm_render.h"

#include <ctype.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The maps by image name, as bits (db_search.h); the order of the has_map answer. */
static const struct {
    const char *map;
    unsigned bit;
} map_bits[] = {
    {"diffuse", DB_MAP_DIFFUSE},
    {"roughness", DB_MAP_ROUGHNESS},
    {"metalness", DB_MAP_METALNESS},
    {"normals", DB_MAP_NORMALS},
    {"sheen", DB_MAP_SHEEN},
    {"alpha", DB_MAP_ALPHA},
    {"diffuse_delta", DB_MAP_DIFFUSE_DELTA},
    {"roughness_delta", DB_MAP_ROUGHNESS_DELTA},
};
#define N_MAPS (sizeof map_bits / sizeof map_bits[0])

static const char *const tax_num_names[DB_TAX_NUM] = {"rou", "bri", "con", "fre", "ref"};

static unsigned
map_bit(const char *map)
{
    for (size_t i = 0; map != NULL && i < N_MAPS; i++)
        if (strcmp(map, map_bits[i].map) == 0)
            return map_bits[i].bit;
    return 0;
}

/* ---- the facts of a material ------------------------------------------------------------ */

/* Appends name and its parts to out (space-separated): split at '_' and '-' (the tokenizer
 * does that too), at a lower-case letter followed by a capital ("OakNatural") and between
 * letters and digits ("Oak03"), so that each part is a word of its own. */
static void
name_words(const char *name, char *out, size_t n)
{
    size_t len = (size_t)snprintf(out, n, "%s", name);
    if (len >= n)
        len = n - 1;
    for (const char *p = name; *p && len + 2 < n; p++) {
        bool split = p == name || *p == '_' || *p == '-';
        if (!split) {
            unsigned char a = (unsigned char)p[-1], b = (unsigned char)*p;
            split = (islower(a) && isupper(b)) || (isalpha(a) && isdigit(b)) ||
                    (isdigit(a) && isalpha(b));
        }
        if (split && len + 2 < n)
            out[len++] = ' ';
        if (*p != '_' && *p != '-')
            out[len++] = *p;
        out[len] = '\0';
    }
}

static const cJSON *
member(const cJSON *doc, const char *key)
{
    return cJSON_IsObject(doc) ? cJSON_GetObjectItemCaseSensitive(doc, key) : NULL;
}

/* The member of the material, else of its metamaterial (R-META-1: the material's value wins). */
static const cJSON *
effective(const cJSON *m, const cJSON *meta, const char *key)
{
    const cJSON *v = member(m, key);
    return v != NULL ? v : member(meta, key);
}

bool
api_search_facts(const char *name, const char *doc, const char *metamaterial_doc,
                 struct db_search_facts *out)
{
    cJSON *m = api_stored_json(doc), *meta = api_stored_json(metamaterial_doc);
    bool ok = (m != NULL || doc == NULL) && (meta != NULL || metamaterial_doc == NULL);
    name_words(name ? name : "", out->words, sizeof out->words);
    snprintf(out->profile, sizeof out->profile, "%s", idm_material_profile(m, meta));
    for (size_t i = 0; idm_map_param(i) != NULL; i++)
        if (effective(m, meta, idm_map_param(i)) != NULL)
            out->maps |= map_bit(idm_map_image(idm_map_param(i)));
    const cJSON *diffuse = effective(m, meta, "DiffuseMap");
    if (cJSON_IsString(diffuse))
        snprintf(out->thumbnail, sizeof out->thumbnail, "%s", diffuse->valuestring);
    const cJSON *tax = effective(m, meta, "Taxonomy");
    cJSON *resolved = NULL;
    if (cJSON_IsObject(tax)) {
        enum idm_result r = idm_taxonomy_resolve(tax, &resolved);
        if (r == IDM_NOMEM)
            ok = false;
    }
    if (resolved != NULL) {
        const cJSON *mat = member(resolved, "mat"), *coa = member(resolved, "coa");
        const char *cls = cJSON_IsString(mat) ? idm_taxonomy_class(mat->valuestring) : NULL;
        if (cls != NULL) {
            snprintf(out->cls, sizeof out->cls, "%s", cls);
            snprintf(out->mat, sizeof out->mat, "%s", mat->valuestring);
            if (cJSON_IsString(coa))
                snprintf(out->coa, sizeof out->coa, "%s", coa->valuestring);
            for (int k = 0; k < DB_TAX_NUM; k++) {
                const cJSON *v = member(resolved, tax_num_names[k]);
                if (cJSON_IsNumber(v))
                    out->num[k] = v->valuedouble;
            }
        }
    }
    cJSON_Delete(resolved);
    cJSON_Delete(m);
    cJSON_Delete(meta);
    return ok;
}

/* ---- the query --------------------------------------------------------------------------- */

static const char *const classes[] = {"wood",  "metal",       "plastic", "mineral",
                                      "cover", "transparent", "other"};
static const char *const coas[] = {"nc", "wa", "sh", "fi", "oi", "pu", "ep", "el", "an", "pc"};

static bool
one_of(const char *v, const char *const *list, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (strcmp(v, list[i]) == 0)
            return true;
    return false;
}

#define Q_MAX 256
#define Q_WORDS 8

/* The code point of the UTF-8 sequence at p and its length in *len; -1 when it is none. */
static long
utf8_at(const unsigned char *p, size_t *len)
{
    long c = p[0];
    size_t n = c < 0x80             ? 1
               : (c & 0xe0) == 0xc0 ? 2
               : (c & 0xf0) == 0xe0 ? 3
               : (c & 0xf8) == 0xf0 ? 4
                                    : 0;
    if (n == 0)
        return -1;
    if (n > 1)
        c &= 0x7f >> n;
    for (size_t i = 1; i < n; i++) {
        if ((p[i] & 0xc0) != 0x80)
            return -1;
        c = (c << 6) | (p[i] & 0x3f);
    }
    *len = n;
    return c;
}

/* Whether code point c separates words: the ASCII separators q allows, and the punctuation and
 * symbol blocks the FTS5 tokenizer (unicode61) splits at too (Latin-1 signs, general
 * punctuation such as the en dash, CJK punctuation), so that no quoted word of q holds two
 * tokens (a phrase, which the index, detail=none, cannot answer). */
static bool
separates(long c)
{
    return (c < 0x80 && strchr(" _-.,/", (int)c) != NULL && c != 0) || (c >= 0x80 && c <= 0xbf) ||
           c == 0xd7 || c == 0xf7 || (c >= 0x2000 && c <= 0x206f) || (c >= 0x3000 && c <= 0x303f);
}

/* q as an FTS5 expression: each word quoted ("oak" "natural"), a word ending in '*' a prefix
 * ("nat"*). Words are runs of ASCII letters and digits and of other letters; space, '_', '-',
 * '.', ',', '/' and Unicode punctuation separate them. False for anything else (other ASCII,
 * invalid UTF-8), more than Q_WORDS words or none.
 *
 * Whole words by default: a whole word is a lazy walk of one doclist in the index, and so is
 * a prefix of 2 or 3 characters (prefix indexes, 0006), while a longer prefix makes FTS5 merge
 * the doclists of every word it begins, about 8 ms for a common one in a million materials. */
static bool
q_expression(const char *q, char *out, size_t n)
{
    size_t len = 0, words = 0, cl = 0;
    out[0] = '\0';
    if (strlen(q) > Q_MAX)
        return false;
    const unsigned char *p = (const unsigned char *)q;
    while (*p) {
        long c = utf8_at(p, &cl);
        if (c < 0)
            return false;
        if (separates(c)) {
            p += cl;
            continue;
        }
        if (c < 0x80 && !isalnum((int)c))
            return false;
        if (++words > Q_WORDS)
            return false;
        out[len++] = '"';
        while (*p && (c = utf8_at(p, &cl)) >= 0 && !separates(c) &&
               (c >= 0x80 || isalnum((int)c)) && len + cl + 4 < n) {
            memcpy(out + len, p, cl);
            len += cl;
            p += cl;
        }
        out[len++] = '"';
        if (*p == '*') {
            out[len++] = '*';
            p++;
        }
        out[len++] = ' ';
        out[len] = '\0';
        if (*p != '\0' && (c = utf8_at(p, &cl)) >= 0 && !separates(c))
            return false; /* a '*' inside a word, a quote, invalid UTF-8, ... */
        if (*p != '\0' && c < 0)
            return false;
    }
    if (words == 0)
        return false;
    out[--len] = '\0';
    return true;
}

/* The value of a number parameter into *v (NaN when absent); answers 400 when it is no
 * finite number. */
static bool
number_param(const struct api_request *req, struct api_response *res, const char *key, double *v)
{
    *v = NAN;
    const char *s = api_query(req, key);
    if (s == NULL)
        return true;
    char *end = NULL;
    double d = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(d) || isspace((unsigned char)s[0])) {
        char detail[96];
        snprintf(detail, sizeof detail, "%s must be a number", key);
        api_problem_at(res, 400, "R-API-QUERY", "query", key, detail);
        return false;
    }
    *v = d;
    return true;
}

/* Appends &key=value, percent-encoded, to the next link being built. */
static void
link_param(struct api_text *t, const char *key, const char *value)
{
    if (value == NULL)
        return;
    api_text_printf(t, "%s%s=", t->len > 0 && t->p[t->len - 1] != '?' ? "&" : "", key);
    for (const unsigned char *p = (const unsigned char *)value; *p; p++) {
        if (isalnum(*p) || strchr("-_.~,", *p) != NULL)
            api_text_put(t, (const char *)p, 1);
        else
            api_text_printf(t, "%%%02X", *p);
    }
}

struct search_ctx {
    struct api_text items;
    size_t n;
    int64_t last;
};

static void
one_hit(void *arg, const struct db_search_hit *h)
{
    struct search_ctx *c = arg;
    struct api_text *t = &c->items;
    api_text_puts(t, c->n++ ? ",{\"project\":" : "{\"project\":");
    api_text_string(t, h->project);
    api_text_puts(t, ",\"name\":");
    api_text_string(t, h->name);
    api_text_printf(t, ",\"revision\":%" PRId64 ",\"profile\":", h->revision);
    api_text_string(t, h->profile);
    if (h->cls[0] != '\0') {
        api_text_puts(t, ",\"class\":");
        api_text_string(t, h->cls);
        api_text_puts(t, ",\"taxonomy\":{\"mat\":");
        api_text_string(t, h->mat);
        if (h->coa[0] != '\0') {
            api_text_puts(t, ",\"coa\":");
            api_text_string(t, h->coa);
        }
        for (int k = 0; k < DB_TAX_NUM; k++)
            if (!isnan(h->num[k]))
                api_text_printf(t, ",\"%s\":%.17g", tax_num_names[k], h->num[k]);
        api_text_puts(t, "}");
    }
    api_text_puts(t, ",\"maps\":[");
    size_t nm = 0;
    for (size_t i = 0; i < N_MAPS; i++)
        if (h->maps & map_bits[i].bit) {
            api_text_puts(t, nm++ ? "," : "");
            api_text_string(t, map_bits[i].map);
        }
    char buf[DB_NAME_MAX * 3 + 64];
    snprintf(buf, sizeof buf, "/v1/projects/%s/materials/%s", h->project, h->name);
    api_text_puts(t, "],\"links\":{\"self\":");
    api_text_string(t, buf);
    if (h->thumbnail[0] != '\0') {
        snprintf(buf, sizeof buf, "/v1/projects/%s/textures/%s/images/diffuse_low", h->project,
                 h->thumbnail);
        api_text_puts(t, ",\"thumbnail\":");
        api_text_string(t, buf);
    }
    api_text_puts(t, "}}");
    c->last = h->id;
}

static bool
bad(struct api_response *res, const char *key, const char *detail)
{
    api_problem_at(res, 400, "R-API-QUERY", "query", key, detail);
    return false;
}

/* Reads every filter into q (match into the caller's buffer); answers 400 naming the first
 * bad parameter and returns false. *project_given: a project name was given. */
static bool
read_query(struct api_request *req, struct api_response *res, struct db_search_query *q,
           char *match, size_t match_len, const char **project)
{
    const char *v = api_query(req, "q");
    if (v != NULL) {
        if (!q_expression(v, match, match_len))
            return bad(res, "q",
                       "q must be 1 to 8 words of letters and digits (separated by spaces, "
                       "'_', '-', '.', ',' or '/'; a word ending in '*' is a prefix), at most "
                       "256 characters");
        q->match = match;
    }
    if ((v = api_query(req, "class")) != NULL) {
        if (!one_of(v, classes, sizeof classes / sizeof classes[0]))
            return bad(res, "class",
                       "class must be one of wood, metal, plastic, mineral, cover, transparent, "
                       "other (R-TAX)");
        q->cls = v;
    }
    if ((v = api_query(req, "mat")) != NULL) {
        if (idm_taxonomy_class(v) == NULL)
            return bad(res, "mat", "mat must be a material code of the taxonomy (R-TAX), e.g. oak");
        q->mat = v;
    }
    if ((v = api_query(req, "coa")) != NULL) {
        if (!one_of(v, coas, sizeof coas / sizeof coas[0]))
            return bad(res, "coa",
                       "coa must be a coating code of the taxonomy (R-TAX): nc wa sh fi oi pu "
                       "ep el an pc");
        q->coa = v;
    }
    if ((v = api_query(req, "profile")) != NULL) {
        if (strcmp(v, "phong") != 0 && strcmp(v, "pbr") != 0)
            return bad(res, "profile", "profile must be phong or pbr (R-PROF)");
        q->profile = v;
    }
    if ((v = api_query(req, "has_map")) != NULL) {
        char list[256];
        if (strlen(v) >= sizeof list)
            return bad(res, "has_map", "has_map is too long");
        snprintf(list, sizeof list, "%s", v);
        char *save = NULL;
        for (char *w = strtok_r(list, ",", &save); w != NULL; w = strtok_r(NULL, ",", &save)) {
            unsigned bit = map_bit(w);
            if (bit == 0)
                return bad(res, "has_map",
                           "has_map takes map names separated by commas: diffuse, roughness, "
                           "metalness, normals, sheen, alpha, diffuse_delta, roughness_delta");
            q->maps |= bit;
        }
        if (q->maps == 0)
            return bad(res, "has_map", "has_map names no map");
    }
    for (int k = 0; k < DB_TAX_NUM; k++) {
        char lo[16], hi[16];
        snprintf(lo, sizeof lo, "%s_min", tax_num_names[k]);
        snprintf(hi, sizeof hi, "%s_max", tax_num_names[k]);
        if (!number_param(req, res, lo, &q->min[k]) || !number_param(req, res, hi, &q->max[k]))
            return false;
        if (!isnan(q->min[k]) && !isnan(q->max[k]) && q->min[k] > q->max[k])
            return bad(res, hi, "the range is empty: its _max is below its _min");
    }
    if ((v = api_query(req, "project")) != NULL) {
        if (idm_name_check(v, strlen(v)) != IDM_NAME_OK)
            return bad(res, "project", "project must be a project name (R-NAME-1)");
        *project = v;
    }
    return true;
}

void
api_search(struct api_request *req, struct api_response *res)
{
    struct db_search_query q = {0};
    for (int k = 0; k < DB_TAX_NUM; k++)
        q.min[k] = q.max[k] = NAN;
    char match[Q_MAX * 2 + 64];
    const char *project = NULL;
    struct api_page page;
    if (!read_query(req, res, &q, match, sizeof match, &project) ||
        !api_page_params(req, res, &page))
        return;
    if (page.has_after) {
        char *end = NULL;
        long long after = strtoll(page.after, &end, 10);
        if (end == page.after || *end != '\0' || after <= 0)
            return (void)bad(res, "cursor",
                             "cursor is not one this server gave out; start again without it");
        q.after = (int64_t)after;
    }
    const struct api_caller *c = &req->caller;
    bool reads = c->authenticated && db_scope_includes((enum db_scope)c->scope, DB_SCOPE_READ);
    q.all_private = reads && c->project_id == 0;
    q.also_private = reads ? c->project_id : 0;
    struct search_ctx sc = {0};
    bool more = false;
    enum db_result r = DB_OK;
    api_text_puts(&sc.items, "{\"items\":[");
    if (project != NULL) {
        /* a project the caller may not read is one without hits, as one that does not exist */
        struct db_project p;
        r = db_project_lookup(req->ctx->db, project, &p);
        if (r == DB_OK) {
            q.project_id = api_caller_may_read(c, &p) ? p.id : -1;
            db_project_cleanup(&p);
        } else if (r == DB_NOT_FOUND) {
            q.project_id = -1;
            r = DB_OK;
        }
    }
    if (r == DB_OK && q.project_id != -1)
        r = db_search(req->ctx->db, &q, page.limit, one_hit, &sc, &more);
    if (r == DB_REFUSED) { /* a word the index splits where q_expression did not */
        free(sc.items.p);
        (void)bad(res, "q", "q could not be read as words; use letters and digits");
        return;
    }
    if (r != DB_OK) {
        free(sc.items.p);
        api_db_failure(res, r);
        return;
    }
    api_text_puts(&sc.items, "],\"next\":");
    if (more) {
        struct api_text next = {0};
        char pos[32], cursor[64], limit[16];
        api_text_puts(&next, "/v1/materials?");
        static const char *const keys[] = {"q",       "class",   "mat",     "coa",     "profile",
                                           "has_map", "project", "rou_min", "rou_max", "bri_min",
                                           "bri_max", "con_min", "con_max", "fre_min", "fre_max",
                                           "ref_min", "ref_max"};
        for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
            link_param(&next, keys[i], api_query(req, keys[i]));
        snprintf(limit, sizeof limit, "%zu", page.limit);
        link_param(&next, "limit", limit);
        snprintf(pos, sizeof pos, "%" PRId64, sc.last);
        api_cursor(pos, cursor, sizeof cursor);
        link_param(&next, "cursor", cursor);
        api_text_string(&sc.items, next.p ? next.p : "");
        sc.items.oom |= next.oom;
        free(next.p);
    } else {
        api_text_puts(&sc.items, "null");
    }
    api_text_puts(&sc.items, "}");
    api_answer_text(res, 200, &sc.items);
}
