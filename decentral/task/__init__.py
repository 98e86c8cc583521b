"""The reach task: targets, success tolerance and reward, the geometric optimum."""
