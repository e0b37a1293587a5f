#include "arm_variables.h"
#include "variables.h"

void arm_read_variables(ArmParams *arm, const double *r, const int *iv)
{
    int i, k;
    for (i = 0; i < NDOF; i++) {
        arm->a[i] = r[VR_dh_a + i];
        arm->alpha[i] = r[VR_dh_alpha + i];
        arm->d[i] = r[VR_dh_d + i];
        arm->offset[i] = r[VR_dh_offset + i];
        arm->mass[i] = r[VR_mass + i];
        for (k = 0; k < 3; k++)
            arm->com[i][k] = r[VR_com + 3 * i + k];
        for (k = 0; k < 6; k++)
            arm->inertia[i][k] = r[VR_inertia + 6 * i + k];
    }
    for (k = 0; k < 3; k++)
        arm->gravity[k] = r[VR_gravity + k];
    if (iv[VR_dh_modified])
        arm_from_modified_dh(arm);
    arm_prepare(arm);
}
