/* A user's main for the exported controller: reads a sensor CSV
 * (time [s], body_acc [m/s^2], wheel_acc [m/s^2], deflection [m]; SI units,
 * '#' comment lines and one header line skipped), calls mrs_step once per row
 * and prints "time,current" with 17 significant digits. Sensor cells may read nan
 * or inf (a faulty reading: the controller drops and counts it). At the end the
 * mode and fault counters of mrs_status go to stderr.
 *
 *   mrsuspension export --controller skyhook --observer kalman --out out
 *   cc -std=c99 -O2 -I out out/mrs_controller.c examples/mrs_replay_main.c -lm -o replay
 *   ./replay run.csv > currents.csv
 */
#include <stdio.h>
#include <stdlib.h>
#include "mrs_controller.h"

int main(int argc, char **argv)
{
    char line[1024];
    mrs_state s;
    FILE *f;
    int header_seen = 0;
    if (argc != 2) {
        fprintf(stderr, "usage: %s FILE.csv\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    mrs_init(&s);
    printf("time,current\n");
    while (fgets(line, sizeof line, f)) {
        double t, meas[3];
        if (line[0] == '#' || line[0] == '\n' || line[0] == '\r')
            continue;
        if (!header_seen) {
            header_seen = 1;
            continue;
        }
        if (sscanf(line, "%lf,%lf,%lf,%lf", &t, &meas[0], &meas[1], &meas[2]) != 4) {
            fprintf(stderr, "cannot parse line: %s", line);
            return 1;
        }
        printf("%.17g,%.17g\n", t, mrs_step(&s, meas));
    }
    fclose(f);
    {
        mrs_status_t st;
        mrs_status(&s, &st);
        fprintf(stderr, "mode %ld, observer_resets %ld, fallback_entries %ld, fallback_samples %ld; "
                "nonfinite %ld/%ld/%ld, out_of_range %ld/%ld/%ld, stuck %ld/%ld/%ld, missing %ld/%ld/%ld "
                "(body_acc/wheel_acc/deflection)\n",
                st.mode, st.observer_resets, st.fallback_entries, st.fallback_samples,
                st.body_acc_nonfinite, st.wheel_acc_nonfinite, st.deflection_nonfinite,
                st.body_acc_out_of_range, st.wheel_acc_out_of_range, st.deflection_out_of_range,
                st.body_acc_stuck, st.wheel_acc_stuck, st.deflection_stuck,
                st.body_acc_missing, st.wheel_acc_missing, st.deflection_missing);
    }
    return 0;
}
