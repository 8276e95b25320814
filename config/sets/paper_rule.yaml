# The paper's avoidance (auv-launch --set-file config/sets/paper_rule.yaml): its Steps 3-5, the side and the
# penalty latched and held until the obstacle is passed (docs/avoidance.md, "The paper's rule"), with the sonar's
# fan level, in the horizontal plane at the vehicle's depth, as the paper computes the penalty. make run reproduces
# the paper with it, bit for bit as before issue 28; the default (config/params.yaml) is the predictive rule with
# a fan fixed to the hull, which make run records beside it (paper-<method>-predictive).
guidance.avoidance.rule: paper
sonar.mount: level
