<controller epochs='300'>
  <robotserver host='localhost'
               port='7020'
               time='200'
               bumpers='2'
               maxspeed='200'
               sonarrange='100'
               closehighmeasurements='false'
               enablelog='false'
               collideanddie='false'
               sonarcount='9'
               world='corridor-turns' nextworld='corridor-obstacles' changeafter='200'/>
  <senmp configs='48'
         offsetsigma='0.050'
         normalizephase='true'
         normalizefeedback='false'
         normalizetau='false'
         resetactionpotential='false'
         locksigma='false'
         enablenodeoutputlog='false'
         enablenodeactionpotentiallog='false'>
    <neuralnetwork format='1' biasnodes='2'>
      <layer id='0' size='11' type='input' function='linear' time='0' />
      <layer id='1' size='20' function='pulsed' time='2' />
      <layer id='2' size='20' function='pulsed' time='4' />
      <layer id='3' size='4' type='output' function='pulsed' time='6' />
      <connection from='0' to='1,2,3' function='forward,recurrent'
                  time='1,7' />
      <connection from='1' to='2,3' function='forward,recurrent'
                  time='3,7' />
      <connection from='2' to='3' function='forward,recurrent'
                  time='5,7' />
      <connection from='0' to='0' function='recurrent'
                  time='7'/>
      <connection from='1' to='1' function='recurrent'
                  time='7'/>
      <connection from='2' to='2' function='recurrent'
                  time='7'/>
      <connection from='3' to='3' function='recurrent'
                  time='7'/>
      <interval id='forward' begin='0' end='6' />
      <interval id='recurrent' begin='7' end='7' />
    </neuralnetwork>
  </senmp>
</controller>
