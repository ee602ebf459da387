// Sentences more than one panel writes about a distribution response. Pure.

/** "Learner trained for this utility (#2, dst-debt:…)." and the like; `spec` is the learner's compact spec. */
export function answeredByText(dist, spec) {
  const learnerUtility = spec ?? dist.learner_utility?.name ?? "–";
  switch (dist.answered_by) {
    case "learner":
      return `Learner trained for this utility (#${dist.learner}, ${learnerUtility}).`;
    case "nearest-learner":
      return `Nearest learner (#${dist.learner}, its utility ${learnerUtility}), re-scored by the asked utility.`;
    case "conditioned":
      return `Conditioned agent: the policy learned for exactly these parameters (${dist.utility_spec ?? learnerUtility}).`;
    case "nearest-conditioned":
      return `Outside the trained ranges: the policy conditioned on the nearest trained parameters (${dist.truth?.learner_utility ?? learnerUtility}), re-scored by the asked utility.`;
    case "rescalarised":
      return `Re-scalarised learned distribution of learner #${dist.learner} (${learnerUtility}): one-step policy improvement; may miss the new optimum.`;
    default:
      return `answered by ${dist.answered_by}`;
  }
}

/** The compact spec of the learner that answered `dist`, from its agent's listing (else the truth's). */
export function learnerSpecOf(agents, dist) {
  const agent = (agents || []).find((a) => a.id === dist.agent);
  return agent?.learners?.find((l) => l.index === dist.learner)?.spec ?? dist.truth?.learner_utility ?? null;
}
