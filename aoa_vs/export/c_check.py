"""C99 source of ``aoa_vs_check``: the exported sensor (and monitor) over a CSV on stdin.

Input: a header line naming the columns (``time_s`` first, the flight files' column names, any
order; columns the sensor does not read are ignored), then one line of numbers per sample.
Output: the header of :func:`aoa_vs.runtime.pipeline.output_columns` and one line per sample,
formatted as ``aoa-vs stream`` formats it (``%.17g``, ``nan``), so the two can be compared
number by number. Exit status 2 with a one-line message on bad input.
"""

from __future__ import annotations

from ..runtime.calibration import CalibrationSpec
from ..runtime.pipeline import VANE_COLUMN, output_columns
from ..runtime.spec import SensorSpec
from .c_sensor import EXPORT_VERSION, c_string


def check_source(spec: SensorSpec, monitor: bool, sensitivity: bool,
                 calibration: CalibrationSpec | None = None) -> str:
    cal = calibration is not None
    header = ",".join(output_columns(spec, monitor=monitor, sensitivity=sensitivity,
                                     calibration=cal))
    has_d = sensitivity and bool(spec.weight_columns)
    vane_name = calibration.design.vane_column if cal else VANE_COLUMN
    includes = ('#include "aoa_vs_monitor.h"\n' if monitor else "") + \
        ('#include "aoa_vs_calibration.h"\n' if cal else "")
    vane_decl = "    int vane_col = -1;\n    aoa_vs_real vane = (aoa_vs_real)NAN;\n" \
        if monitor or cal else ""
    if monitor:
        vane_decl += "    aoa_vs_monitor_state mon;\n    aoa_vs_monitor_output mo;\n" \
            "    int mon_seen = 0;\n"
    if cal:
        vane_decl += ("    int q_col = -1, tas_col = -1, frozen, said = 0;\n"
                      "    aoa_vs_cal_state cal;\n    aoa_vs_real alpha, alpha_cal;\n")
    what = "the calibration's" if cal else "the monitor's"
    vane_find = f"""    vane_col = find(names, n_names, {c_string(vane_name)});
    if (vane_col < 0) {{
        fail(0, "input lacks column " {c_string(vane_name)} " ({what} vane)");
    }}
""" if monitor or cal else ""
    if cal:
        for var, col in (("q_col", calibration.design.pitch_rate_column),
                         ("tas_col", calibration.design.airspeed_column)):
            vane_find += f"""    {var} = find(names, n_names, {c_string(col)});
    if ({var} < 0) {{
        fail(0, "input lacks column " {c_string(col)} " (the calibration's vane model)");
    }}
"""
        vane_find += "    aoa_vs_cal_init(&cal);\n"
    if monitor:
        vane_find += """    aoa_vs_monitor_init(&mon);
    mo.alarm = 0;
    mo.test = mo.fault_class = 0;
    mo.mean_up = mo.mean_down = mo.variance = mo.stuck = 0;
"""
    vane_read = "        vane = (aoa_vs_real)vals[vane_col];\n" if monitor or cal else ""
    # the chain of aoa_vs.runtime.pipeline.OnboardSensor.step
    est = "alpha" if cal else "out.alpha_deg"
    mon_step = f"""        if (out.status == AOA_VS_OK && isfinite(vane) && isfinite({est})) {{
            aoa_vs_monitor_step(&mon, vane, {est}, &mo);
            mon_seen = 1;
        }}
""" if monitor else ""
    if cal:
        alarm = "mon_seen && mo.alarm" if monitor else "0"
        mon_step = """        frozen = cal.status != AOA_VS_CAL_CALIBRATING;
        alpha = out.status == AOA_VS_OK ?
                aoa_vs_cal_correct(&cal, out.alpha_deg, out.dalpha_dlnw_deg) : (aoa_vs_real)NAN;
""" + mon_step + f"""        aoa_vs_cal_step(&cal, out.alpha_deg, out.dalpha_dlnw_deg, vane,
                        (aoa_vs_real)vals[q_col], (aoa_vs_real)vals[tas_col], {alarm});
        alpha_cal = frozen ? alpha : (aoa_vs_real)NAN;
        if (!said && cal.status != AOA_VS_CAL_CALIBRATING) {{
            said = 1;
            fprintf(stderr, "aoa_vs_check: calibration %s at t=%.2f s (%s)%s%s; weight error "
                    "%+.2f %%%s\\n", aoa_vs_cal_status_name(cal.status),
                    (double)cal.frozen_index / AOA_VS_CAL_RATE_HZ,
                    aoa_vs_cal_frozen_by_name(cal.frozen_by), cal.reason ? ": refused, " : "",
                    aoa_vs_cal_reason_name(cal.reason), 100.0 * (double)cal.weight_error,
                    cal.weight_flag ? "; WEIGHT CHECK flagged the entered weight" : "");
        }}
"""
    cal_alpha_print = """        putchar(',');
        num((double)alpha_cal);
""" if cal else ""
    cal_print = """        printf(",%s,", aoa_vs_cal_status_name(cal.status));
        num(100.0 * (double)cal.weight_error);
        putchar(',');
        num((double)cal.correction_scale);
        putchar(',');
        num((double)cal.correction_deg);
        putchar(',');
        num((double)cal.p_entry);
        putchar(',');
        num((double)cal.p_vane);
        putchar(',');
        num((double)cal.residual_rms_deg);
        printf(",%d", cal.weight_flag);
""" if cal else ""
    mon_print = """        printf(",%d,%s,%s,", mon_seen ? mo.alarm : 0,
               mon_seen ? aoa_vs_monitor_test_name(mo.test) : "",
               mon_seen ? aoa_vs_fault_class_name(mo.fault_class) : "");
        num(mon_seen ? (double)mo.mean_up : 0.0);
        putchar(',');
        num(mon_seen ? (double)mo.mean_down : 0.0);
        putchar(',');
        num(mon_seen ? (double)mo.variance : 0.0);
        putchar(',');
        num(mon_seen ? (double)mo.stuck : 0.0);
""" if monitor else ""
    d_print = """        putchar(',');
        num((double)out.dalpha_dlnw_deg);
""" if has_d else ""
    env_print = """        if (out.outside_envelope >= 0) {
            printf(",%d", out.outside_envelope);
        } else {
            fputs(",", stdout);
        }
""" if spec.envelope is not None else ""
    return f"""/* aoa_vs_check.c: runs the exported sensor over a CSV flight on stdin.
 * Generated by aoa-vs export (export format {EXPORT_VERSION}); do not edit.
 *   cc -std=c99 -O2 *.c -lm -o aoa_vs_check && ./aoa_vs_check < flight.csv > estimates.csv
 * Input: header line (time_s first, flight-log column names, any order, extra columns
 * ignored), one line of numbers per sample. Output: {header}
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aoa_vs_sensor.h"
{includes}
#define MAX_LINE 65536
#define MAX_COLUMNS 1024

static void fail(long line, const char *msg)
{{
    if (line > 0) {{
        fprintf(stderr, "aoa_vs_check: stdin line %ld: %s\\n", line, msg);
    }} else {{
        fprintf(stderr, "aoa_vs_check: %s\\n", msg);
    }}
    exit(2);
}}

/* Split a line in place at commas; trims blanks and the line end. Returns the field count. */
static int split(char *line, char *fields[], int max)
{{
    int n = 0;
    char *p = line;
    for (;;) {{
        char *end = p, *q;
        while (*end != ',' && *end != '\\0' && *end != '\\n' && *end != '\\r') {{
            ++end;
        }}
        q = end;
        while (*p == ' ' || *p == '\\t') {{
            ++p;
        }}
        while (q > p && (q[-1] == ' ' || q[-1] == '\\t')) {{
            --q;
        }}
        if (n == max) {{
            return -1;
        }}
        fields[n++] = p;
        if (*end != ',') {{
            *q = '\\0';
            return n;
        }}
        *q = '\\0';
        p = end + 1;
    }}
}}

static int find(char *names[], int n, const char *name)
{{
    int k;
    for (k = 0; k < n; ++k) {{
        if (strcmp(names[k], name) == 0) {{
            return k;
        }}
    }}
    return -1;
}}

static void num(double v)
{{
    if (isnan(v)) {{
        fputs("nan", stdout);
    }} else if (isinf(v)) {{
        fputs(v > 0 ? "inf" : "-inf", stdout);
    }} else {{
        printf("%.17g", v);
    }}
}}

static char head_buf[MAX_LINE], line_buf[MAX_LINE];
static char *names[MAX_COLUMNS], *fields[MAX_COLUMNS];
static double vals[MAX_COLUMNS];

int main(void)
{{
    aoa_vs_sensor_state s;
    aoa_vs_sensor_output out;
    aoa_vs_real in[AOA_VS_N_INPUTS];
    int col[AOA_VS_N_INPUTS];
    int n_names, k;
    long line = 1;
    char missing[MAX_LINE] = "";
{vane_decl}
    if (fgets(head_buf, MAX_LINE, stdin) == NULL) {{
        fail(0, "no header line on stdin");
    }}
    n_names = split(head_buf, names, MAX_COLUMNS);
    if (n_names < 1 || strcmp(names[0], "time_s") != 0) {{
        fail(1, "the header must name the columns, time_s first");
    }}
    for (k = 0; k < AOA_VS_N_INPUTS; ++k) {{
        col[k] = find(names, n_names, aoa_vs_input_name(k));
        if (col[k] < 0 && strlen(missing) + strlen(aoa_vs_input_name(k)) + 3 < MAX_LINE) {{
            strcat(missing, missing[0] ? ", " : "");
            strcat(missing, aoa_vs_input_name(k));
        }}
    }}
    if (missing[0]) {{
        fprintf(stderr, "aoa_vs_check: input lacks the model's column(s) %s\\n", missing);
        return 2;
    }}
{vane_find}    aoa_vs_sensor_init(&s);
    puts({c_string(header)});
    while (fgets(line_buf, MAX_LINE, stdin) != NULL) {{
        int n;
        ++line;
        if (strchr(line_buf, '\\n') == NULL && !feof(stdin)) {{
            fail(line, "line too long");
        }}
        if (line_buf[strspn(line_buf, " \\t\\r\\n")] == '\\0') {{
            continue;  /* blank line */
        }}
        n = split(line_buf, fields, MAX_COLUMNS);
        if (n != n_names) {{
            fail(line, "not as many fields as the header names");
        }}
        for (k = 0; k < n; ++k) {{
            char *end;
            vals[k] = strtod(fields[k], &end);
            if (end == fields[k] || *end != '\\0') {{
                fail(line, "a field is not a number");
            }}
        }}
        for (k = 0; k < AOA_VS_N_INPUTS; ++k) {{
            in[k] = (aoa_vs_real)vals[col[k]];
        }}
        aoa_vs_sensor_step(&s, in, &out);
{vane_read}{mon_step}        num(vals[0]);
        putchar(',');
        num((double)out.alpha_deg);
{cal_alpha_print}{d_print}        printf(",%s", aoa_vs_status_name(out.status));
{env_print}{cal_print}{mon_print}        putchar('\\n');
    }}
    return 0;
}}
"""


__all__ = ["check_source"]
