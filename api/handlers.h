/*
 * handlers: the handler functions of api/, one file per resource, declared here for the
 * route table (routes.c). Internal to api/.
 */
#ifndef API_HANDLERS_H
#define API_HANDLERS_H

#include "api.h"

/* system.c */
api_handler_fn api_healthz;
api_handler_fn api_root;
api_handler_fn api_openapi;

#endif
