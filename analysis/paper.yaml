# The analysis plan of Tabatabaei & Taheri (paper section 4.4, Table 2): for each of the ten
# statements a two-way mixed ANOVA with Model within subjects (each respondent rated both robot
# videos) and Robotics Knowledge between subjects (12 experts, 24 novices), alpha 0.05.
# Everything under `nonparametric`, `reliability`, `power` and `corrections` goes beyond the paper;
# the report labels it so.
name: paper
description: >-
  Two-way mixed ANOVA per statement: Model (screen-trained vs VR-trained, within) x Robotics
  Knowledge (novices vs experts, between), as in the paper's Table 2.

subject: respondent

factors:
  # `levels` maps the value in responses.csv to the label of the tables, in the paper's column order.
  within:
    name: model
    label: Model
    levels:
      screen: 2D Animation
      vr: Virtual Reality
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
  # Beyond the paper: rank-based checks of the two main effects.
  nonparametric:
    within: wilcoxon
    between: mann_whitney
  # Beyond the paper: the four groups of statements the paper discusses in section 4.4
  # (as in questionnaires/nao_gaze_evaluation.yaml), with Cronbach's alpha.
  reliability:
    ci: 0.95
    subscales:
      satisfaction: [s1, s2]
      human_likeness: [s3, s4, s5]
      attention_and_intelligence: [s6, s7]
      understanding: [s8, s9, s10]
  # Beyond the paper: how many respondents give 80% power at the observed effects, from
  # simulated respondents calibrated to the observed cell means and SDs; sizes are totals,
  # split 1:2 between experts and novices as in the data.
  power:
    target: 0.8
    simulations: 200
    simulator: survey       # the survey stage's respondent model; `bootstrap` resamples respondents
    sizes: [18, 36, 54, 72, 108, 144, 216, 288]

# Beyond the paper: Holm's correction across the ten statements, each effect its own family.
corrections: [holm]
