/*
 * `idmatd healthcheck`: asks a running server on this machine for GET /healthz and exits 0 when
 * it answers 200, 1 otherwise. For container health checks, so that the image needs no curl.
 */
#include "srv_args.h"
#include "srv_commands.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

int
srv_cmd_healthcheck(int argc, char **argv)
{
    const char *port_text = getenv("IDMATD_PORT");
    const struct srv_arg args[] = {SRV_ARG_STR("port", &port_text)};
    enum srv_args_result ar = srv_args_parse("healthcheck", argc, argv, args, 1, NULL, 0, NULL);
    if (ar != SRV_ARGS_OK) {
        fprintf(ar == SRV_ARGS_HELP ? stdout : stderr,
                "usage: idmatd healthcheck [--port N]  (default $IDMATD_PORT, 8080)\n");
        return ar == SRV_ARGS_HELP ? 0 : 2;
    }
    long port = port_text && *port_text ? strtol(port_text, NULL, 10) : 8080;
    if (port <= 0 || port > 65535) {
        fprintf(stderr, "idmatd healthcheck: bad port\n");
        return 2;
    }
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct timeval tv = {5, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    struct sockaddr_in sin = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    sin.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    static const char req[] =
        "GET /healthz HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n";
    char buf[64] = {0};
    int ok = fd >= 0 && connect(fd, (struct sockaddr *)&sin, sizeof sin) == 0 &&
             write(fd, req, sizeof req - 1) == (ssize_t)(sizeof req - 1) &&
             read(fd, buf, sizeof buf - 1) >= 12 && strncmp(buf, "HTTP/1.1 200", 12) == 0;
    if (fd >= 0)
        close(fd);
    if (!ok)
        fprintf(stderr, "idmatd healthcheck: no healthy server on 127.0.0.1:%ld\n", port);
    return ok ? 0 : 1;
}
