# The paper's analysis plan (analysis/paper.yaml) with Model as a three-level within factor: the
# screen-trained model, the VR-trained model and the robot's own awareness (the baseline of
# protocols/paper-with-baseline.yaml). Two-way mixed ANOVA per statement, Model (3 levels, within) x
# Robotics Knowledge (between), alpha 0.05, with the Greenhouse-Geisser correction of the within
# effects (Mauchly's test, GG and HF epsilons in sphericity.csv) and the three pairs of models
# compared with Holm's adjustment. The tests that take exactly two within levels (the Wilcoxon and
# Mann-Whitney checks, the power simulation, the AB/BA crossover) are left out.
name: paper-with-baseline
description: >-
  Two-way mixed ANOVA per statement: Model (screen-trained vs VR-trained vs the robot's own
  awareness, within, Greenhouse-Geisser corrected) x Robotics Knowledge (novices vs experts,
  between), with Holm-adjusted pairs of models.

subject: respondent

factors:
  # `levels` maps the value in responses.csv to the label of the tables, in the paper's column order.
  within:
    name: model
    label: Model
    levels:
      screen: 2D Animation
      vr: Virtual Reality
      awareness: Basic Awareness
  between:
    name: knowledge
    label: Knowledge
    levels:
      novice: Novices
      expert: Experts

dependent_variables:
  column: score
  by: statement
  include: all            # every statement in the responses, s1 .. s10
  label: Statement

alpha: 0.05

tests:
  mixed_anova:
    # Type III as SPSS, JASP and R's afex report it; the design is unbalanced (12/24), where
    # pingouin's Type II (ss_type: 2) gives a different Model main effect.
    ss_type: 3
  # Beyond the paper: the four groups of statements the paper discusses in section 4.4
  # (as in questionnaires/nao_gaze_evaluation.yaml), with Cronbach's alpha.
  reliability:
    ci: 0.95
    subscales:
      satisfaction: [s1, s2]
      human_likeness: [s3, s4, s5]
      attention_and_intelligence: [s6, s7]
      understanding: [s8, s9, s10]
  # Beyond the paper: partial eta squared with its 90% CI (noncentral F, as R's effectsize) and
  # generalized eta squared (afex's ges) for every effect.
  effect_sizes:
    ci: 0.90
  # Beyond the paper: sphericity of the three levels (Mauchly), the within effects' p corrected by
  # Greenhouse-Geisser as afex reports them by default.
  sphericity:
    correction: GG
  # Beyond the paper: the three pairs of models (screen-vr, screen-awareness, vr-awareness),
  # Holm-adjusted (emmeans' pairs).
  pairwise:
    adjust: holm
  # Beyond the paper: the aligned rank transform ANOVA (ARTool's method), robust to the ratings
  # being ordinal.
  art: {}
  # Beyond the paper: the ratings as ordinal, a cumulative link mixed model per statement (logit,
  # Model x Knowledge, a random intercept per respondent; 10-node adaptive quadrature) and one across
  # all statements (a random intercept per statement too; Laplace), as R's ordinal::clmm fits them.
  clmm:
    crossed: true
  # Beyond the paper: JZS Bayes factors, each effect as a t test (BayesFactor's ttestBF, r = sqrt(2)/2).
  bayes:
    r: 0.7071067811865476
  # Beyond the paper: normality of the residuals (Shapiro-Wilk, Q-Q plot) and Levene across the
  # groups; reported, not used to choose a test.
  assumptions:
    levene_center: mean

# Beyond the paper: Holm's correction across the ten statements, each effect its own family.
corrections: [holm]

# Beyond the paper: APA-style text and table (apa.txt, apa.csv), an R script reproducing the ANOVA
# with afex (analysis.R) and the responses as SPSS files with labels (responses_long/_wide.sav).
outputs:
  apa: {}
  exports:
    r_script: true
    spss: true
