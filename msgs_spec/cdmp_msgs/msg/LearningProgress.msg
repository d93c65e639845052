# Published on /cdmp/learning_progress after every PI2 update.
std_msgs/Header header
string task
uint64 seed
uint32 update                # 1-based index of the update just finished
uint32 updates_total
uint32 rollouts_done         # exploratory rollouts executed so far
float64 cost_mean            # over the rollouts of this update
float64 cost_std
float64 cost_min
float64 eval_cost            # noise-free rollout of the updated policy (NaN if not evaluated)
bool eval_success            # task outcome of that rollout
float64 noise_std            # exploration standard deviation used in this update
