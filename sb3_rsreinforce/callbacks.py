"""Callbacks for RSReinforce."""

from stable_baselines3.common.callbacks import BaseCallback


class StopAfterEpisodes(BaseCallback):
    """
    Stop training once ``max_episodes`` episodes have ended, *after* the update that used them.

    SB3's ``StopTrainingOnMaxEpisodes`` stops at the step that ends the last episode, which, for an algorithm that
    learns from whole-episode batches, is before that batch's update. This callback lets the update happen and stops
    at the first step of the next rollout (that one step is taken, and counted in ``num_timesteps``, but not learned
    from). With ``n_episodes`` dividing ``max_episodes``, training uses exactly ``max_episodes`` episodes: with several
    envs RSReinforce's batch episodes are counted, not those an env runs while it waits for the others' to end.

    :param max_episodes: number of episodes after which to stop (counted over all envs, from the callback's start; for
        RSReinforce, the episodes of its batches)
    :param verbose: verbosity
    """

    def __init__(self, max_episodes: int, verbose: int = 0):
        super().__init__(verbose=verbose)
        if isinstance(max_episodes, bool) or not isinstance(max_episodes, int) or max_episodes < 1:
            raise ValueError(f"max_episodes must be a positive integer, got {max_episodes!r}")
        self.max_episodes = max_episodes
        self.n_episodes = 0
        self._reached = False

    def _on_rollout_start(self) -> None:
        self._reached = self.n_episodes >= self.max_episodes

    def _on_step(self) -> bool:
        if self._reached:
            if self.verbose:
                print(f"Stopping training after {self.n_episodes} episodes")
            return False
        dones = self.locals["dones"]
        recording = self.locals.get("recording")  # RSReinforce: which envs' episodes are in the batch
        self.n_episodes += int(dones.sum() if recording is None else (dones & recording).sum())
        return True
