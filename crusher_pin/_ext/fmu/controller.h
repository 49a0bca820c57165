/* The digital controller as a co-simulation FMU's model (controller.c): its state. */
#ifndef CRUSHER_FMU_CONTROLLER_H
#define CRUSHER_FMU_CONTROLLER_H

typedef struct {
    int handle;    /* the compiled controller (crusher_chain.h), 0: none yet */
    long samples;
} ControllerState;

#endif
