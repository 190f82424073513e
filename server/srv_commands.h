/*
 * srv_commands: the subcommands of the idmatd binary. Each takes the arguments after its own
 * name and returns the process exit status (0 success, 1 failure at run time, 2 bad usage or
 * unusable configuration).
 */
#ifndef SRV_COMMANDS_H
#define SRV_COMMANDS_H

int srv_cmd_serve(int argc, char **argv);
int srv_cmd_healthcheck(int argc, char **argv);
int srv_cmd_token(int argc, char **argv);
int srv_cmd_gc(int argc, char **argv);
int srv_cmd_check(int argc, char **argv);
int srv_cmd_derive(int argc, char **argv);
int srv_cmd_import(int argc, char **argv);
int srv_cmd_export(int argc, char **argv);
int srv_cmd_backup(int argc, char **argv);
int srv_cmd_migrate(int argc, char **argv);

#endif
