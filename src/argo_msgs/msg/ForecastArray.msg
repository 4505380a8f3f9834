# header.stamp = time of the last observation the forecasts start from.
std_msgs/Header header
# Name of the forecasting method that produced these (e.g. const_vel, nn_map_prune, best).
string method
ObjectForecast[] forecasts
