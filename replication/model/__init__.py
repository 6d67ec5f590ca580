"""The paper's model: the state values learned by TD (Sec. II-B, III-B), view estimation by the TD error (Sec. II-C
to II-E) and its compiled twin, the objective eq. (7) descends, perception (Sec. III-A), and the demonstrator's
behaviour (Sec. III-B).  Nothing here knows about experiments, caching or reports."""
