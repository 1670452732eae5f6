"""The paper's section titles and figure captions (Kumaran, J. Fluid Mech. 2008), as printed.

One place for the paper's words that the validation report sets beside our figures; the
numbers the paper prints stay with the section that reproduces them (``PAPER_C`` in
``top_layer``, ``PRINTED_ANGLES`` in ``bulk``, ...). Symbols are written in Unicode; markers
of the printed figures are given by name (circles, triangles, ...).
"""

from __future__ import annotations

SECTIONS = {
    3: "Bulk flow",
    4: "Boundary layer solution at the bottom surface",
    5: "Boundary layer solution at the top surface",
    6: "Uniform approximation",
    7: "Results",
}

CAPTIONS = {
    2: "The parameter φ⁽²⁾(1 − (y/h))² (equation (3.17)) as a function of φ⁽⁰⁾ for the rough nearly elastic "
       "model with a_t = 0 (circles), a_t = 0.2 (triangles), a_t = 1.0 (inverted triangles), a_t = 5.0 "
       "(diamonds). The broken lines show the results when the pair distribution function is given by the "
       "Carnahan–Starling equation of state (equation (2.6)), and the solid lines show the results when the "
       "pair distribution function is given by the high-density equation of state (equation (2.7)).",
    3: "As figure 2 but for the partially rough nearly elastic model.",
    4: "Volume fraction φ as a function of the ratio of the height and particle diameter, (y/d), for the rough "
       "nearly elastic model (solid line); the partially rough nearly elastic model (dashed line) with "
       "a_t = 1.0, for h = 40d, e_n = 0.5, θ = 22.00° (circles), h = 40d, e_n = 0.7, θ = 21.05° (triangles), "
       "h = 40d, e_n = 0.9, θ = 19.23° (inverted triangles) and h = 40d, e_n = 0.98, θ = 11.01° (diamonds). "
       "The pair distribution function was assumed to be the high-density equation of state (equation (2.7)) "
       "in all cases.",
    5: "The function H(φ_o) (equation (4.12)) as a function of e_n for the rough particle model with a_t = 0, "
       "and φ_o = 0.64 (triangles), φ_o = 0.6 (inverted triangles), φ_o = 0.5 (+), a_t = 0.3 (×). The solid "
       "lines show the results when the pair distribution function is given by the Carnahan–Starling equation "
       "of state (equation (2.6)), and the broken lines show the results when the pair distribution function "
       "is given by the high-density equation of state (equation (2.7)).",
    6: "As figure 5 but for the partially rough particle model.",
    7: "Contours in the φ_o − e_n plane where H(φ_o) = 0 for the rough particle model for a_t = 0 (triangles), "
       "a_t = 0.2 (inverted triangles), a_t = 1.0 (+), a_t = 5.0 (×). A boundary layer solution that "
       "decreases exponentially into the bulk exists below the lines shown in the figure.",
    8: "As figure 7 but for the partially rough particle model.",
    9: "The function Ψ(αY†), which is the solution of (5.5), as a function of αY†.",
    10: "The scaled temperature T* (equation (7.1)) (circles), the ratio of the actual temperature and the outer "
        "solution, T*/(1 − (y/h)) (diamonds), the ratio of the volume fraction and its bulk value, φ/φ_o "
        "(triangles), and the ratio of the pair distribution function and its bulk value, χ/χ_o (inverted "
        "triangles), as a function of (y/h) for a flow with bulk volume fraction φ_o = 0.6, bulk pair "
        "distribution function χ_o = 21.34, and angle of inclination θ = 19.92°. The broken lines show the "
        "leading-order solution for the temperature, T*_o = (1 − (y/h)), and the strain rate, "
        "γ̇*_o = (1 − (y/h))^(1/2).",
    11: "The length scales l_φ (triangles), l_χ (circles), both scaled by the particle diameter d, and the ratio "
        "l_χ/l_φ (inverted triangles) as a function of (φ_c − φ), where φ_c = 0.64 is the volume fraction at "
        "close packing. The broken line shows a slope of −1.",
    12: "(a) Volume fraction, (b) scaled temperature and (c) scaled strain rate in the upper boundary layer "
        "region for a flowing granular layer with h = 40d, e_n = 0.8, e_t = 1.0, and volume fraction for the "
        "outer solution φ_o = 0.6 for βd = 1.0 in the boundary condition (4.9). Results for other values of β "
        "are indistinguishable from these. The solid lines show the results of the numerical solution of the "
        "momentum and energy equations, (3.1) and (3.3), with the zero temperature boundary condition at the "
        "top surface (circles), and the zero flux condition at the top surface (triangles). The broken lines "
        "show the results of the solution of the approximate equation (6.4), and the dotted lines show the "
        "asymptotic solution (5.13). The asymptotic results are not shown in (a) for clarity.",
    13: "(a) Volume fraction and (b) scaled temperature as a function of height for a flowing granular layer "
        "with h = 40d, e_n = 0.8, e_t = 1.0, and volume fraction for the outer solution φ_o = 0.6, "
        "corresponding to angle of inclination 19.91°, for different values of the parameter (βd) in the "
        "boundary condition (4.9): βd = 3.0, 1.0, 0.3, 0.1, 0.0, −0.1, −0.3, −1.0. The solid lines show the "
        "results of the numerical solution of the momentum and energy equations, (3.1) and (3.3), the broken "
        "lines show the results of the solution (5.13). The asymptotic results are not shown in (a) for "
        "clarity.",
    14: "(a) Volume fraction and (b) scaled temperature as a function of height for a flowing granular layer "
        "with h = 40d, βd = 1.0 in boundary condition (4.9), the volume fraction for the outer solution is "
        "φ_o = 0.6 and for different coefficients of normal and tangential restitution: e_n = 0.85, e_t = 1.0, "
        "θ = 18.36°; e_n = 0.8, e_t = 1.0, θ = 19.91°; e_n = 0.7, e_t = 1.0, θ = 21.80°; e_n = 0.8, "
        "e_t = 0.8, θ = 21.58°. The solid lines show the results of the numerical solution of the momentum and "
        "energy equations (3.1) and (3.3), the broken lines show the results of the solution of the "
        "approximate equation (6.4), and the dotted lines show the asymptotic solution (5.13). The asymptotic "
        "results are not shown in (a) for clarity.",
    15: "(a) Volume fraction and (b) temperature as a function of height for a flowing granular layer with "
        "h = 40d, βd = 1.0 in boundary condition (4.9), e_n = 0.8 and e_t = 1.0 for different values of the "
        "volume fraction for the outer solution φ_o: φ_o = 0.52, θ = 20.09°; φ_o = 0.55, θ = 20.01°; "
        "φ_o = 0.58, θ = 19.95°; φ_o = 0.6, θ = 19.91°; φ_o = 0.62, θ = 19.88°; φ_o = 0.63, θ = 19.87°. The "
        "solid lines show the results of the numerical solution of the momentum and energy equations, (3.1) "
        "and (3.3), the broken lines show the results of the solution of the approximate equation (6.4), and "
        "the dotted lines show the asymptotic solution (5.13). The asymptotic results are not shown in (a) for "
        "clarity.",
    16: "(a) Volume fraction and (b) scaled temperature for a flowing granular layer with βd = 1.0 in boundary "
        "condition (4.9), e_n = 0.8, e_t = 1.0, and volume fraction for the outer solution φ_o = 0.6 and angle "
        "of inclination θ = 19.911° for different values of h. The solid lines show the results of the "
        "numerical solution of the momentum and energy equations, (3.1) and (3.3), the broken lines show the "
        "results of the solution (5.13). The asymptotic results are not shown in (a) for clarity.",
    17: "The scaled temperature T* as a function of the scaled height y/h, obtained from a solution of the "
        "simplified equation (6.4) with Ad² = 1, and with βd = 1 in the boundary condition (4.9), for "
        "different values of the total height: h = 40d, 20d, 10d, 8d, 6d, 5.6d. The temperature decreases to "
        "zero at h = 5.55d.",
    18: "The scaled minimum height h_stop/d as a function of the parameter Ad² in equation (6.4) for different "
        "values of the parameter βd in the boundary condition (4.9): βd = 0.1, 0.3, 1.0, 3.0, 10.0. The broken "
        "line shows h_stop for a flow with zero temperature boundary condition at the base. The upper dotted "
        "line shows a slope of −0.5, while the lower dotted line shows a slope of −1.0.",
    19: "The minimum height h_stop/d as a function of the parameter βd in equation (4.9) for different values "
        "of the parameter Ad² in the boundary condition (6.4): Ad² = 0.01, 0.1, 1.0, 10.0. The dotted line "
        "shows a slope of 1.0.",
    20: "The minimum height h_stop as a function of tan(θ), where θ is the angle of inclination, for different "
        "values of the parameter β in the boundary condition (4.9). Results are shown for β = 0.1 (circles) "
        "and βd = 10.0 (+); the results for the other values βd = 0.3, βd = 1.0 and βd = 3.0 are in between "
        "these two curves. The constitutive relations for the partially rough particle model were used, with "
        "coefficients of restitution e_n = 0.85 and e_t = 1.0 (solid line), e_n = 0.8 and e_t = 1.0 (broken "
        "line), e_n = 0.7 and e_t = 1.0 (dot-dashed line), and e_n = 0.8 and e_t = 0.8 (dotted line).",
}

#: the paper's section of each figure
FIGURE_SECTION = {**{n: 3 for n in (2, 3, 4)}, **{n: 4 for n in (5, 6, 7, 8)}, 9: 5,
                  **{n: 7 for n in range(10, 21)}}

#: the figures of the paper's headline scene (h = 40 d, e_n = 0.8, phi_o = 0.6), which the complete
#: model does not reach (erratum 19) and the paper's fixed top condition may explain
HEADLINE_FIGURES = (10, 12, 13, 14, 15, 16)
