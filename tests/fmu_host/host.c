/* A co-simulation host that is not Python, as OpenModelica's or Simulink's FMU import
   is: it loads an FMI 2.0 FMU's binary, steps it, reads one output, frees it and exits.

   host BINARY RESOURCES_URI GUID STEP_SIZE STEPS VALUE_REFERENCE
   prints each call's status, the log messages and the output after the last step. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *environment, const char *instance, int status, const char *category,
                   const char *message, ...) {
    printf("log %d %s\n", status, message);
}

int main(int argc, char **argv) {
    if (argc != 7) {
        fprintf(stderr, "usage: host BINARY RESOURCES_URI GUID STEP_SIZE STEPS VALUE_REFERENCE\n");
        return 2;
    }
    double step = atof(argv[4]);
    int steps = atoi(argv[5]);
    unsigned int output = (unsigned int)atoi(argv[6]);
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const fmi2CallbackFunctions *, int, int) = dlsym(library, "fmi2Instantiate");
    int (*setup)(fmi2Component, int, double, double, int, double) = dlsym(library, "fmi2SetupExperiment");
    int (*enter)(fmi2Component) = dlsym(library, "fmi2EnterInitializationMode");
    int (*leave)(fmi2Component) = dlsym(library, "fmi2ExitInitializationMode");
    int (*do_step)(fmi2Component, double, double, int) = dlsym(library, "fmi2DoStep");
    int (*get_real)(fmi2Component, const unsigned int *, size_t, double *) = dlsym(library, "fmi2GetReal");
    int (*terminate)(fmi2Component) = dlsym(library, "fmi2Terminate");
    void (*free_instance)(fmi2Component) = dlsym(library, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component instance = instantiate("host", 1, argv[3], argv[2], &callbacks, 0, 1);
    if (!instance) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    printf("setup %d\n", setup(instance, 0, 0.0, 0.0, 1, steps * step));
    printf("enter %d\n", enter(instance));
    printf("exit %d\n", leave(instance));
    int status = 0;
    for (int k = 0; k < steps && status == 0; k++) {
        status = do_step(instance, k * step, step, 1);
    }
    printf("step %d\n", status);
    if (status == 0) {
        double value;
        get_real(instance, &output, 1, &value);
        printf("output %.17g\n", value);
    }
    if (status == 0) {
        printf("terminate %d\n", terminate(instance));
    }
    free_instance(instance);
    dlclose(library);
    return 0;
}
