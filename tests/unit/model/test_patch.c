/* idm_merge_patch: RFC 7396, its appendix A examples and section 3 example, table-driven. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "idm_patch.h"

struct pcase {
    const char *target, *patch, *result; /* ' for "; target NULL: absent */
};

static const struct pcase cases[] = {
    /* RFC 7396 appendix A */
    {"{'a':'b'}", "{'a':'c'}", "{'a':'c'}"},
    {"{'a':'b'}", "{'b':'c'}", "{'a':'b','b':'c'}"},
    {"{'a':'b'}", "{'a':null}", "{}"},
    {"{'a':'b','b':'c'}", "{'a':null}", "{'b':'c'}"},
    {"{'a':['b']}", "{'a':'c'}", "{'a':'c'}"},
    {"{'a':'c'}", "{'a':['b']}", "{'a':['b']}"},
    {"{'a':{'b':'c'}}", "{'a':{'b':'d','c':null}}", "{'a':{'b':'d'}}"},
    {"{'a':[{'b':'c'}]}", "{'a':[1]}", "{'a':[1]}"},
    {"['a','b']", "['c','d']", "['c','d']"},
    {"{'a':'b'}", "['c']", "['c']"},
    {"{'a':'foo'}", "null", "null"},
    {"{'a':'foo'}", "'bar'", "'bar'"},
    {"{'e':null}", "{'a':1}", "{'e':null,'a':1}"},
    {"[1,2]", "{'a':'b','c':null}", "{'a':'b'}"},
    {"{}", "{'a':{'bb':{'ccc':null}}}", "{'a':{'bb':{}}}"},
    /* RFC 7396 section 3 */
    {"{'title':'Goodbye!','author':{'givenName':'John','familyName':'Doe'},"
     "'tags':['example','sample'],'content':'This will be unchanged'}",
     "{'title':'Hello!','phoneNumber':'+01-123-456-7890','author':{'familyName':null},"
     "'tags':['example']}",
     "{'title':'Hello!','author':{'givenName':'John'},'tags':['example'],"
     "'content':'This will be unchanged','phoneNumber':'+01-123-456-7890'}"},
    /* an absent target; names match case-sensitively; a patch on an entity */
    {NULL, "{'a':{'b':null,'c':1}}", "{'a':{'c':1}}"},
    {NULL, "3", "3"},
    {"{'A':1}", "{'a':null}", "{'A':1}"},
    {"{'Name':'Oak','Shininess':2,'Diffuse':{'Red':0.1,'Green':0.2,'Blue':0.3}}",
     "{'Shininess':null,'Diffuse':{'Red':0.9}}",
     "{'Name':'Oak','Diffuse':{'Red':0.9,'Green':0.2,'Blue':0.3}}"},
};

static void
test_merge_patch_table(void **state)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *target = cases[i].target ? parse_q(cases[i].target) : NULL;
        cJSON *patch = parse_q(cases[i].patch), *out = NULL;
        char *before = target ? cJSON_PrintUnformatted(target) : NULL;
        print_message("case %zu\n", i);
        assert_int_equal(idm_merge_patch(target, patch, &out), IDM_OK);
        expect_json(out, cases[i].result);
        if (target) { /* the target is not modified */
            char *after = cJSON_PrintUnformatted(target);
            assert_string_equal(before, after);
            cJSON_free(after);
        }
        expect_json(patch, cases[i].patch);
        cJSON_free(before);
        cJSON_Delete(out);
        cJSON_Delete(patch);
        cJSON_Delete(target);
    }
}

/* Replaced members keep their place, new ones are appended (stable documents, ETags). */
static void
test_merge_patch_order(void **state)
{
    cJSON *target = parse_q("{'a':1,'b':{'x':1},'c':3}");
    cJSON *patch = parse_q("{'b':7,'d':4,'a':{'n':null}}"), *out = NULL;
    assert_int_equal(idm_merge_patch(target, patch, &out), IDM_OK);
    char *text = cJSON_PrintUnformatted(out);
    assert_string_equal(text, "{\"a\":{},\"b\":7,\"c\":3,\"d\":4}");
    cJSON_free(text);
    cJSON_Delete(out);
    assert_int_equal(idm_merge_patch(target, NULL, &out), IDM_BADARG);
    assert_null(out);
    cJSON_Delete(patch);
    cJSON_Delete(target);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_merge_patch_table),
        cmocka_unit_test(test_merge_patch_order),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
