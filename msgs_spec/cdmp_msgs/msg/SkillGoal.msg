# Execute a library skill toward a joint goal (the ~/skill_goal topic; the ~/execute_skill action
# does the same with feedback, a result and cancel).
string skill
sensor_msgs/JointState goal   # the named joints' goals (others keep the skill's own goal)
float64 duration_s            # 0: the demonstration's
